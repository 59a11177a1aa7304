//! 3-D cloud → 2-D `LaserScan` by azimuth binning (`pointcloud_to_laserscan`), and the 6-DoF
//! pose projected to SE(2) for the 2-D grid.

use std::f64::consts::PI;

use nalgebra::{Isometry3, UnitQuaternion};
use ogm::Pose2;
use serde::{Deserialize, Serialize};

use super::Point;

/// Binning settings. Heights are relative to the sensor, in the *levelled* sensor frame (roll
/// and pitch of the pose removed), so a tilted sensor still cuts a horizontal slice.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanParams {
    pub z_min: f64,
    pub z_max: f64,
    pub range_min: f64,
    pub range_max: f64,
    /// Number of azimuth bins over [−π, π).
    pub bins: usize,
}

impl Default for ScanParams {
    fn default() -> Self {
        ScanParams {
            z_min: -0.3,
            z_max: 0.5,
            range_min: 0.5,
            range_max: 30.0,
            bins: 720,
        }
    }
}

/// A `sensor_msgs/LaserScan`: bin `i` covers azimuths `[angle_min + i·inc, angle_min + (i+1)·inc)`
/// and holds the nearest return in it within `[range_min, range_max]`; without one, REP 117's
/// codes: `−∞` when the band's only points were closer than `range_min`, `+∞` when they were all
/// beyond `range_max` (no return within range), NaN when the band had no point at all.
#[derive(Clone, Debug, PartialEq)]
pub struct LaserScan {
    pub angle_min: f64,
    pub angle_increment: f64,
    pub range_min: f64,
    pub range_max: f64,
    pub ranges: Vec<f32>,
}

impl LaserScan {
    /// Centre angle of bin `i`.
    pub fn angle(&self, i: usize) -> f64 {
        self.angle_min + (i as f64 + 0.5) * self.angle_increment
    }

    /// Beam end points in the world for `world_from_sensor` and whether each is a return;
    /// `+∞` bins (nothing within range) become free rays of length `free_range` (skipped when
    /// `free_range <= 0`); `−∞` and NaN bins say nothing and are skipped.
    /// This is the input of `ogm::LogOddsGrid::insert_scan`.
    pub fn endpoints(
        &self,
        world_from_sensor: &Pose2,
        free_range: f64,
    ) -> (Vec<(f64, f64)>, Vec<bool>) {
        let mut ends = Vec::with_capacity(self.ranges.len());
        let mut hit = Vec::with_capacity(self.ranges.len());
        for (i, &r) in self.ranges.iter().enumerate() {
            let a = self.angle(i);
            let (r, h) = if r.is_finite() {
                (r as f64, true)
            } else if r == f32::INFINITY && free_range > 0.0 {
                (free_range, false)
            } else {
                continue;
            };
            ends.push(world_from_sensor.transform(r * a.cos(), r * a.sin()));
            hit.push(h);
        }
        (ends, hit)
    }

    /// Inserts the scan into a 2-D log-odds grid at the projected pose.
    pub fn insert_into(
        &self,
        grid: &mut ogm::LogOddsGrid,
        world_from_sensor: &Pose2,
        free_range: f64,
    ) {
        let (ends, hit) = self.endpoints(world_from_sensor, free_range);
        grid.insert_scan((world_from_sensor.x, world_from_sensor.y), &ends, &hit);
    }
}

/// Bins `points` (sensor frame) by azimuth. `level_from_sensor` removes roll and pitch (use
/// [`level_rotation`] of the pose, or identity for an upright sensor).
pub fn cloud_to_scan(
    points: &[Point],
    level_from_sensor: &UnitQuaternion<f64>,
    p: &ScanParams,
) -> LaserScan {
    let n = p.bins.max(1);
    let inc = 2.0 * PI / n as f64;
    let mut ranges = vec![f32::NAN; n];
    for q in points {
        if !q.iter().all(|v| v.is_finite()) {
            continue;
        }
        let v = level_from_sensor * nalgebra::Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64);
        if v.z < p.z_min || v.z > p.z_max {
            continue;
        }
        let r = v.x.hypot(v.y);
        let Some(i) = azimuth_bin(v.y.atan2(v.x), n) else {
            continue;
        };
        let b = &mut ranges[i];
        if r < p.range_min {
            // Something is there, too close to range: unless a real return is, say so.
            if !b.is_finite() {
                *b = f32::NEG_INFINITY;
            }
        } else if r > p.range_max {
            if b.is_nan() {
                *b = f32::INFINITY;
            }
        } else if b.is_finite() {
            *b = b.min(r as f32);
        } else {
            *b = r as f32;
        }
    }
    LaserScan {
        angle_min: -PI,
        angle_increment: inc,
        range_min: p.range_min,
        range_max: p.range_max,
        ranges,
    }
}

/// Bin of azimuth `a` among `n` bins over [−π, π): the angle is normalised to [−π, π) first
/// (so +π lands in bin 0 with −π), and the index is clamped against rounding at the top edge.
pub fn azimuth_bin(a: f64, n: usize) -> Option<usize> {
    if !a.is_finite() || n == 0 {
        return None;
    }
    let two_pi = 2.0 * PI;
    let mut w = (a + PI).rem_euclid(two_pi) - PI;
    if w >= PI {
        w -= two_pi;
    }
    let i = ((w + PI) / two_pi * n as f64).floor();
    Some((i.max(0.0) as usize).min(n - 1))
}

/// Roll/pitch part of `world_from_sensor`: the rotation that maps sensor vectors into a frame with
/// the sensor's yaw but a vertical z axis.
pub fn level_rotation(world_from_sensor: &Isometry3<f64>) -> UnitQuaternion<f64> {
    let yaw = yaw_of(&world_from_sensor.rotation);
    UnitQuaternion::from_euler_angles(0.0, 0.0, -yaw) * world_from_sensor.rotation
}

fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    // Heading of the sensor's x axis in the world plane.
    let x = q * nalgebra::Vector3::x();
    x.y.atan2(x.x)
}

/// SE(3) → SE(2): x, y and the heading of the sensor's x axis.
pub fn project_pose(world_from_sensor: &Isometry3<f64>) -> Pose2 {
    Pose2::new(
        world_from_sensor.translation.x,
        world_from_sensor.translation.y,
        yaw_of(&world_from_sensor.rotation),
    )
}
