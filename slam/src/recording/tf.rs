//! A small transform buffer: each child frame has one parent, with a fixed transform
//! (`/tf_static`) or a time series (`/tf`, odometry), interpolated at a stamp.
use std::collections::HashMap;

use nalgebra::Isometry3;
use ogm::Pose2;

/// `(stamp s, parent_from_child)`, sorted by stamp.
pub type Series = Vec<(f64, Isometry3<f64>)>;

/// Frame names without ROS 1's leading `/`.
pub fn frame(name: &str) -> &str {
    name.trim_start_matches('/')
}

#[derive(Default)]
struct Edge {
    parent: String,
    fixed: Option<Isometry3<f64>>,
    series: Series,
}

#[derive(Default)]
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
    /// Children published under two parents (the second parent is ignored).
    pub conflicts: Vec<String>,
}

impl TfBuffer {
    pub fn add(&mut self, parent: &str, child: &str, stamp: f64, t: Isometry3<f64>, fixed: bool) {
        let (parent, child) = (frame(parent), frame(child));
        let e = self.edges.entry(child.to_string()).or_insert_with(|| Edge {
            parent: parent.to_string(),
            ..Default::default()
        });
        if e.parent != parent {
            let c = format!("{child} (under {} and {parent})", e.parent);
            if !self.conflicts.contains(&c) {
                self.conflicts.push(c);
            }
            return;
        }
        if fixed {
            e.fixed = Some(t);
        } else {
            e.series.push((stamp, t));
        }
    }

    /// Sort every series by stamp (messages of several publishers interleave).
    pub fn sort(&mut self) {
        for e in self.edges.values_mut() {
            e.series.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
    }

    /// The series of `parent → child`, if that edge exists with that parent.
    pub fn series(&self, parent: &str, child: &str) -> Option<&Series> {
        let e = self.edges.get(frame(child))?;
        (e.parent == frame(parent) && !e.series.is_empty()).then_some(&e.series)
    }

    /// `ancestor_from_child` at `stamp`, walking up from `child`. Time series are read at the
    /// nearest end outside their span: this is for fixed mounts that happen to be on `/tf`.
    pub fn lookup(&self, ancestor: &str, child: &str, stamp: f64) -> Option<Isometry3<f64>> {
        let (ancestor, mut at) = (frame(ancestor), frame(child));
        let mut acc = Isometry3::identity();
        for _ in 0..64 {
            if at == ancestor {
                return Some(acc);
            }
            let e = self.edges.get(at)?;
            let t = match e.fixed {
                Some(t) => t,
                None => interpolate(&e.series, stamp, f64::INFINITY)?,
            };
            acc = t * acc;
            at = &e.parent;
        }
        None
    }
}

/// The series at `stamp`: translation lerp, rotation slerp. `None` when `stamp` lies more than
/// `slack` seconds outside the series.
pub fn interpolate(series: &Series, stamp: f64, slack: f64) -> Option<Isometry3<f64>> {
    let (first, last) = (series.first()?, series.last()?);
    if stamp <= first.0 {
        return (first.0 - stamp <= slack).then_some(first.1);
    }
    if stamp >= last.0 {
        return (stamp - last.0 <= slack).then_some(last.1);
    }
    let i = series.partition_point(|s| s.0 <= stamp);
    let (a, b) = (&series[i - 1], &series[i]);
    let span = b.0 - a.0;
    let s = if span > 0.0 {
        (stamp - a.0) / span
    } else {
        0.0
    };
    let rotation =
        a.1.rotation
            .try_slerp(&b.1.rotation, s, 1e-9)
            .unwrap_or(a.1.rotation);
    let translation = a.1.translation.vector.lerp(&b.1.translation.vector, s);
    Some(Isometry3::from_parts(translation.into(), rotation))
}

/// The planar part of a 3-D pose: x, y and the heading of its x axis. `mirrored` when its z axis
/// points down (an upside-down laser: its beam angles turn the other way).
pub fn planar(t: &Isometry3<f64>) -> (Pose2, bool) {
    let x_axis = t.rotation * nalgebra::Vector3::x();
    let z_axis = t.rotation * nalgebra::Vector3::z();
    let p = t.translation.vector;
    (
        Pose2::new(p.x, p.y, x_axis.y.atan2(x_axis.x)),
        z_axis.z < 0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn iso(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    #[test]
    fn chain_and_interpolation() {
        let mut tf = TfBuffer::default();
        tf.add("odom", "/base_link", 1.0, iso(0.0, 0.0, 0.0), false);
        tf.add("odom", "base_link", 2.0, iso(2.0, 0.0, 1.0), false);
        tf.add("base_link", "shell", 0.0, iso(0.1, 0.0, 0.0), true);
        tf.add(
            "shell",
            "laser",
            0.0,
            iso(0.0, 0.2, std::f64::consts::FRAC_PI_2),
            true,
        );
        tf.add("map", "odom", 1.5, iso(5.0, 5.0, 0.0), false);
        tf.add("other", "laser", 0.0, iso(0.0, 0.0, 0.0), true);
        tf.sort();
        assert_eq!(tf.conflicts.len(), 1);
        let m = tf.lookup("base_link", "laser", 0.0).unwrap();
        let (p, mirrored) = planar(&m);
        assert!(
            (p.x - 0.1).abs() < 1e-12 && (p.y - 0.2).abs() < 1e-12,
            "{p:?}"
        );
        assert!((p.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-12 && !mirrored);
        let s = tf.series("odom", "base_link").unwrap();
        let (mid, _) = planar(&interpolate(s, 1.5, 0.0).unwrap());
        assert!(
            (mid.x - 1.0).abs() < 1e-12 && (mid.yaw - 0.5).abs() < 1e-12,
            "{mid:?}"
        );
        assert!(interpolate(s, 2.2, 0.1).is_none());
        assert!(tf.lookup("base_link", "nowhere", 0.0).is_none());
        let flipped = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        assert!(planar(&flipped).1);
    }
}
