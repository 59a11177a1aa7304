//! The corrected-log benchmark (issue 28): map a log whose poses are corrected from odometry
//! made noisy with a seeded model, and score the result against those corrected poses.
//!
//! Poses are paired by scan index, not by timestamp: four of the Radish logs (orebro,
//! belgioioso, freiburg-campus, infinite-corridor) carry constant or unresolvable stamps, with
//! which a timestamp match pairs unrelated scans.
use std::path::Path;
use std::time::Instant;

use ogm::Pose2;

use crate::carmen::CarmenError;
use crate::metrics::{AteReport, SlamMetricsError, ate};
use crate::{LaserScan, Mapper2d, MapperConfig, OdometryNoise, ReadOptions, Trajectory};

#[derive(Debug, thiserror::Error)]
pub enum BenchmarkError {
    #[error(transparent)]
    Read(#[from] CarmenError),
    #[error("{path}: no laser scans")]
    Empty { path: std::path::PathBuf },
    #[error("{path}: scoring: {source}")]
    Score {
        path: std::path::PathBuf,
        source: SlamMetricsError,
    },
}

/// One mapped log under one noise seed.
pub struct NoisyRun {
    pub scans: usize,
    pub beams: usize,
    /// ATE of the mapper's poses (RMSE after SE(2) alignment, metres).
    pub ate: AteReport,
    /// ATE of the noisy odometry itself.
    pub odometry_ate: AteReport,
    /// Seconds the log spans, when its stamps increase and resolve; `None` otherwise.
    pub log_seconds: Option<f64>,
    pub processing_seconds: f64,
    /// CPU seconds the process spent mapping (all threads; Linux only): on a shared machine
    /// wall time also counts other processes' load.
    pub cpu_seconds: Option<f64>,
    /// Scan index of each node.
    pub kept: Vec<usize>,
    /// The corrected poses (by scan index).
    pub truth: Vec<Pose2>,
    pub mapper: Mapper2d,
}

/// Where local SLAM and loop closure went wrong, against the corrected poses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Node steps whose local-SLAM increment is off the true one by > 0.2 m or > 3°.
    pub bad_steps: usize,
    /// The first such node, with its step error (m, °) and match score.
    pub first_bad_step: Option<(usize, f64, f64, f64)>,
    /// Mean match score of the nodes.
    pub mean_score: f64,
    /// Accepted loop closures, and those whose measurement is > 0.5 m or > 3° off the truth.
    pub loops: usize,
    pub wrong_loops: usize,
}

impl NoisyRun {
    pub fn diagnostics(&self) -> Diagnostics {
        let nodes = self.mapper.nodes();
        let truth = |k: usize| self.truth[self.kept[k]];
        let mut d = Diagnostics::default();
        for k in 1..nodes.len() {
            let want = truth(k - 1).inverse().compose(&truth(k));
            let got = nodes[k - 1].local.inverse().compose(&nodes[k].local);
            let e = want.inverse().compose(&got);
            let (et, er) = (e.x.hypot(e.y), ogm::wrap_angle(e.yaw).abs().to_degrees());
            if et > 0.2 || er > 3.0 {
                d.bad_steps += 1;
                d.first_bad_step
                    .get_or_insert((k, et, er, nodes[k].match_score));
            }
        }
        d.mean_score = nodes.iter().map(|n| n.match_score).sum::<f64>() / nodes.len().max(1) as f64;
        for (first, n, rel) in self.mapper.loop_closures() {
            d.loops += 1;
            let want = truth(first).inverse().compose(&truth(n));
            let e = want.inverse().compose(&rel);
            if e.x.hypot(e.y) > 0.5 || ogm::wrap_angle(e.yaw).abs() > 3f64.to_radians() {
                d.wrong_loops += 1;
            }
        }
        d
    }
}

impl NoisyRun {
    /// Log seconds per processing second, when the log has usable stamps.
    pub fn realtime_factor(&self) -> Option<f64> {
        self.log_seconds
            .map(|d| d / self.processing_seconds.max(1e-9))
    }

    /// Log seconds per CPU second of the process.
    pub fn cpu_realtime_factor(&self) -> Option<f64> {
        self.log_seconds
            .zip(self.cpu_seconds)
            .map(|(d, c)| d / c.max(1e-9))
    }
}

/// Seconds spanned by the scans, if their stamps are non-decreasing, resolve to more than one
/// value and span less than a day (a wrapped or %g-rounded clock does not).
pub fn log_duration(scans: &[LaserScan]) -> Option<f64> {
    let (first, last) = (scans.first()?.timestamp, scans.last()?.timestamp);
    let increasing = scans.windows(2).all(|w| w[1].timestamp >= w[0].timestamp);
    let span = last - first;
    (increasing && span > 0.0 && span < 86_400.0).then_some(span)
}

/// CPU time of the whole process (utime + stime of `/proc/self/stat`, 10 ms ticks).
fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = s.get(s.rfind(')')? + 2..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

/// Index-stamped trajectory of `poses` at the scan indices `at`.
fn by_index(at: &[usize], poses: &[Pose2]) -> Trajectory {
    Trajectory::new(at.iter().zip(poses).map(|(&i, p)| (i as f64, *p)).collect())
}

/// Map the corrected log at `path` from odometry perturbed by `noise`, with `cfg`.
pub fn run_noisy_log(
    path: &Path,
    cfg: &MapperConfig,
    noise: &OdometryNoise,
) -> Result<NoisyRun, BenchmarkError> {
    let mut scans = crate::read_log(path, &ReadOptions::default())?.scans;
    if scans.is_empty() {
        return Err(BenchmarkError::Empty {
            path: path.to_path_buf(),
        });
    }
    let truth = noise.perturb_scans(&mut scans);
    let t0 = Instant::now();
    let c0 = process_cpu_seconds();
    let mut mapper = Mapper2d::new(cfg.clone());
    let kept: Vec<usize> = scans
        .iter()
        .enumerate()
        .filter_map(|(i, s)| mapper.insert(s, s.odom).map(|_| i))
        .collect();
    mapper.finish();
    let processing_seconds = t0.elapsed().as_secs_f64();
    let cpu_seconds = c0.zip(process_cpu_seconds()).map(|(a, b)| b - a);
    let score = |source| BenchmarkError::Score {
        path: path.to_path_buf(),
        source,
    };
    let all: Vec<usize> = (0..scans.len()).collect();
    let reference = by_index(&all, &truth);
    let estimate: Vec<Pose2> = mapper.nodes().iter().map(|n| n.global).collect();
    let ate_report = ate(&by_index(&kept, &estimate), &reference, 0.1).map_err(score)?;
    let odom: Vec<Pose2> = scans.iter().map(|s| s.odom).collect();
    let odometry_ate = ate(&by_index(&all, &odom), &reference, 0.1).map_err(score)?;
    Ok(NoisyRun {
        scans: scans.len(),
        beams: scans.iter().map(|s| s.ranges.len()).max().unwrap_or(0),
        ate: ate_report,
        odometry_ate,
        log_seconds: log_duration(&scans),
        processing_seconds,
        cpu_seconds,
        kept,
        truth,
        mapper,
    })
}
