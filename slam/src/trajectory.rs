//! Timestamped 2-D trajectories: TUM (`t x y z qx qy qz qw`) and CSV (`timestamp,x,y,yaw`)
//! reading and writing, plus nearest-timestamp lookup.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ogm::Pose2;

#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// The file could not be read, or a line did not parse.
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error("{path}: {message}")]
    Carmen { path: PathBuf, message: String },
}

/// Poses of one robot, `world_from_robot`, with timestamps in seconds (sorted ascending).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    pub stamps: Vec<f64>,
    pub poses: Vec<Pose2>,
}

impl Trajectory {
    pub fn new(mut pairs: Vec<(f64, Pose2)>) -> Self {
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        Trajectory {
            stamps: pairs.iter().map(|p| p.0).collect(),
            poses: pairs.iter().map(|p| p.1).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.stamps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }

    /// The pose whose stamp is nearest `t`, if within `tolerance` seconds.
    pub fn at(&self, t: f64, tolerance: f64) -> Option<(usize, Pose2)> {
        let i = self.stamps.partition_point(|&s| s < t);
        let mut best: Option<usize> = None;
        for j in [i.wrapping_sub(1), i] {
            if j < self.stamps.len()
                && best.is_none_or(|b| (self.stamps[j] - t).abs() < (self.stamps[b] - t).abs())
            {
                best = Some(j);
            }
        }
        best.filter(|&j| (self.stamps[j] - t).abs() <= tolerance)
            .map(|j| (j, self.poses[j]))
    }

    /// TUM text: `timestamp x y z qx qy qz qw`, z = 0, rotation about z.
    pub fn to_tum(&self) -> String {
        let mut s = String::from("# timestamp x y z qx qy qz qw\n");
        for (t, p) in self.stamps.iter().zip(&self.poses) {
            let (qz, qw) = ((p.yaw / 2.0).sin(), (p.yaw / 2.0).cos());
            let _ = writeln!(s, "{t:.6} {:.6} {:.6} 0 0 0 {qz:.9} {qw:.9}", p.x, p.y);
        }
        s
    }

    /// CSV with a header: `timestamp,x,y,yaw` (metres, radians).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("timestamp,x,y,yaw\n");
        for (t, p) in self.stamps.iter().zip(&self.poses) {
            let _ = writeln!(s, "{t:.6},{:.6},{:.6},{:.9}", p.x, p.y, p.yaw);
        }
        s
    }

    /// Read TUM, CSV (`timestamp,x,y,yaw`, header optional) or a CARMEN log (the scan poses),
    /// chosen by content: a line with commas is CSV, eight numbers TUM, a CARMEN message name a log.
    pub fn read(path: &Path) -> Result<Trajectory, TrajectoryError> {
        let text = std::fs::read(path).map_err(|source| crate::FileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let is_gzip = text.starts_with(&[0x1f, 0x8b]);
        let first = if is_gzip {
            ""
        } else {
            std::str::from_utf8(&text)
                .unwrap_or("")
                .lines()
                .find(|l| !l.trim().is_empty() && !l.starts_with('#'))
                .unwrap_or("")
        };
        let word = first.split_whitespace().next().unwrap_or("");
        if is_gzip
            || word.chars().next().is_some_and(|c| c.is_ascii_uppercase()) && !first.contains(',')
        {
            let log = crate::carmen::read_log(path, &crate::carmen::ReadOptions::default())
                .map_err(|e| TrajectoryError::Carmen {
                    path: path.to_path_buf(),
                    message: e.to_string(),
                })?;
            return Ok(Trajectory::new(
                log.scans.iter().map(|s| (s.timestamp, s.odom)).collect(),
            ));
        }
        let text = String::from_utf8(text).map_err(|_| crate::FileError::Line {
            path: path.to_path_buf(),
            line: 0,
            message: "not UTF-8 text".into(),
        })?;
        parse_text(&text, path)
    }
}

fn parse_text(text: &str, path: &Path) -> Result<Trajectory, TrajectoryError> {
    let mut pairs = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let err = |message: String| {
            TrajectoryError::from(crate::FileError::Line {
                path: path.to_path_buf(),
                line: i + 1,
                message,
            })
        };
        let csv = l.contains(',');
        let fields: Vec<&str> = if csv {
            l.split(',').map(str::trim).collect()
        } else {
            l.split_whitespace().collect()
        };
        if csv && fields[0].parse::<f64>().is_err() && pairs.is_empty() {
            continue; // header
        }
        let nums: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let nums = nums.map_err(|_| err(format!("expected numbers, found {l:?}")))?;
        if nums.iter().any(|v| !v.is_finite()) {
            return Err(err("non-finite value".into()));
        }
        let pose = match (csv, nums.len()) {
            (true, 4) => Pose2::new(nums[1], nums[2], nums[3]),
            (false, 8) => {
                let (qx, qy, qz, qw) = (nums[4], nums[5], nums[6], nums[7]);
                let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
                Pose2::new(nums[1], nums[2], yaw)
            }
            (true, n) => {
                return Err(err(format!(
                    "expected 4 CSV fields timestamp,x,y,yaw, found {n}"
                )));
            }
            (false, n) => {
                return Err(err(format!(
                    "expected 8 TUM fields (timestamp x y z qx qy qz qw), found {n}"
                )));
            }
        };
        pairs.push((nums[0], pose));
    }
    Ok(Trajectory::new(pairs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tum_and_csv_round_trip() {
        let t = Trajectory::new(vec![
            (2.0, Pose2::new(1.0, 2.0, -3.0)),
            (1.0, Pose2::new(0.5, -0.25, 0.7)),
        ]);
        assert_eq!(t.stamps, vec![1.0, 2.0]);
        let dir = tempfile::tempdir().unwrap();
        for (name, text) in [("a.tum", t.to_tum()), ("a.csv", t.to_csv())] {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            let back = Trajectory::read(&p).unwrap();
            assert_eq!(back.stamps, t.stamps);
            for (a, b) in back.poses.iter().zip(&t.poses) {
                assert!((a.x - b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6);
                assert!(ogm::wrap_angle(a.yaw - b.yaw).abs() < 1e-6, "{a:?} {b:?}");
            }
        }
    }

    #[test]
    fn nearest_lookup_respects_tolerance() {
        let t = Trajectory::new(vec![
            (1.0, Pose2::default()),
            (2.0, Pose2::new(1.0, 0.0, 0.0)),
        ]);
        assert_eq!(t.at(1.9, 0.2).map(|p| p.0), Some(1));
        assert_eq!(t.at(1.4, 0.2), None);
        assert_eq!(t.at(0.95, 0.1).map(|p| p.0), Some(0));
    }

    #[test]
    fn bad_lines_are_reported() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.tum");
        std::fs::write(&p, "1 2 3 4 5 6 7 8\n1 2 3\n").unwrap();
        let e = Trajectory::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("b.tum:2:") && e.contains("expected 8 TUM fields"),
            "{e}"
        );
    }
}
