//! Folder sequences of clouds with timestamps.
use std::path::{Path, PathBuf};

use super::{CloudError, fmt_err, is_cloud_file};

/// One frame of a folder sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub path: PathBuf,
    /// Seconds.
    pub stamp: f64,
}

/// Lists the clouds of a folder (`.bin`, `.ply`, `.pcd`), sorted by file name, with timestamps:
///
/// * from `times.txt` in the folder (KITTI style: one time in seconds per line, one line per
///   frame) when it exists;
/// * else from the file stems when they are all numbers with a decimal point or larger than
///   1e9 (seconds; stems over 1e15 are taken as nanoseconds, as ROS stamps);
/// * else frame index × `default_period` seconds (KITTI's `000123.bin` names are indices).
pub fn list_sequence(dir: &Path, default_period: f64) -> Result<Vec<Frame>, CloudError> {
    let io = |source| CloudError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_cloud_file(p))
        .collect();
    paths.sort();
    if paths.is_empty() {
        return Err(fmt_err(
            dir,
            "no point clouds (.bin, .ply, .pcd) in this folder",
        ));
    }
    let times_path = dir.join("times.txt");
    let stamps: Vec<f64> = if times_path.is_file() {
        let text = std::fs::read_to_string(&times_path).map_err(|source| CloudError::Io {
            path: times_path.clone(),
            source,
        })?;
        let t: Vec<f64> = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                l.trim().parse::<f64>().map_err(|_| {
                    fmt_err(
                        &times_path,
                        format!(
                            "line {}: expected a time in seconds, got '{}'",
                            i + 1,
                            l.trim()
                        ),
                    )
                })
            })
            .collect::<Result<_, _>>()?;
        if t.len() != paths.len() {
            return Err(fmt_err(
                &times_path,
                format!(
                    "has {} times for {} clouds in the folder",
                    t.len(),
                    paths.len()
                ),
            ));
        }
        t
    } else {
        let stems: Vec<Option<(f64, bool)>> = paths
            .iter()
            .map(|p| {
                let s = p.file_stem()?.to_str()?;
                s.parse::<f64>().ok().map(|v| (v, s.contains('.')))
            })
            .collect();
        let all_times = stems
            .iter()
            .all(|s| matches!(s, Some((v, dot)) if *dot || *v > 1e9));
        if all_times {
            stems
                .iter()
                .map(|s| {
                    let v = s.map_or(0.0, |s| s.0);
                    if v > 1e15 { v * 1e-9 } else { v }
                })
                .collect()
        } else {
            (0..paths.len())
                .map(|i| i as f64 * default_period)
                .collect()
        }
    };
    for w in stamps.windows(2) {
        if w[1] < w[0] {
            return Err(fmt_err(
                dir,
                format!("timestamps go backwards ({} then {})", w[0], w[1]),
            ));
        }
    }
    Ok(paths
        .into_iter()
        .zip(stamps)
        .map(|(path, stamp)| Frame { path, stamp })
        .collect())
}
