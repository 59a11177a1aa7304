//! A 2-D map run of a scan stream, as `ganslam map` makes it (the laser counterpart of
//! [`crate::lidar3d::pipeline`]): the mapper fed scan by scan, a background cleaner offered the
//! map every N nodes, the run recorded into an MCAP as it goes; then the run's files and its
//! typed report.
use std::path::{Path, PathBuf};
use std::time::Instant;

use ogm::io::{Overlay, SaveOptions, save_map, write_atomic, write_png_preview};
use ogm::{ProbGrid, TrinaryGrid};
use serde::{Deserialize, Serialize};

use crate::cleaning::{BackgroundCleaner, Snapshot};
use crate::recording::RecordingError;
use crate::recording::mcap_out::McapRun;
use crate::{LaserScan, Mapper2d, MapperConfig, OdometryNoise, Trajectory};

#[derive(Debug, thiserror::Error)]
pub enum ScanRunError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A run's file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("writing {path}: {msg}")]
pub struct OutputError {
    pub path: PathBuf,
    pub msg: String,
}

impl OutputError {
    pub fn new(path: &Path, e: &dyn std::fmt::Display) -> OutputError {
        OutputError {
            path: path.to_path_buf(),
            msg: e.to_string(),
        }
    }
}

/// What watches a run beside the mapper.
pub struct Watchers<'a> {
    /// Offered the map every `clean_every` nodes (0: never during the run).
    pub cleaner: Option<&'a BackgroundCleaner>,
    pub clean_every: usize,
    /// Records every scan with its pose, and the map and path every `mcap_map_every` nodes
    /// (0: only at the end).
    pub mcap: Option<&'a mut McapRun>,
    pub mcap_map_every: usize,
}

/// A finished run.
pub struct ScanRun {
    /// The finished mapper (its `stats()` are the run's counters).
    pub mapper: Mapper2d,
    /// Seconds of mapping (the scans fed and the final optimisation).
    pub seconds: f64,
    /// Seconds the scans' stamps span.
    pub log_seconds: f64,
}

/// Map `scans` (each with its odometry guess) with `cfg`; `on_scan` ticks once per scan.
pub fn map_scans(
    scans: &[LaserScan],
    cfg: &MapperConfig,
    mut watchers: Watchers,
    on_scan: &mut dyn FnMut(),
) -> Result<ScanRun, ScanRunError> {
    let log_seconds = match (scans.first(), scans.last()) {
        (Some(a), Some(b)) => b.timestamp - a.timestamp,
        _ => 0.0,
    };
    let t0 = Instant::now();
    let mut mapper = Mapper2d::new(cfg.clone());
    let (mut last_clean, mut last_map) = (0, 0);
    for s in scans {
        let pose = mapper.insert(s, s.odom);
        on_scan();
        let nodes = mapper.nodes().len();
        if let Some(m) = watchers.mcap.as_deref_mut() {
            m.record_scan(s, pose)?;
            if watchers.mcap_map_every > 0 && nodes >= last_map + watchers.mcap_map_every {
                last_map = nodes;
                m.map(s.timestamp, &trinary(&mapper), false)?;
                m.path_of_laser(s.timestamp, &stamped(&mapper.trajectory()))?;
            }
        }
        if let Some(c) = watchers.cleaner
            && watchers.clean_every > 0
            && nodes >= last_clean + watchers.clean_every
        {
            last_clean = nodes;
            c.offer(snapshot(&mapper));
        }
    }
    mapper.finish();
    Ok(ScanRun {
        mapper,
        seconds: t0.elapsed().as_secs_f64(),
        log_seconds,
    })
}

/// The mapper's map and its time channel (when each cell was first observed, by node order).
fn map_and_time(mapper: &Mapper2d) -> (TrinaryGrid, ProbGrid) {
    let lo = mapper.render();
    (
        lo.to_trinary(&mapper.config().thresholds()),
        lo.first_seen(),
    )
}

/// What the background cleaner is offered: the map and its time channel.
fn snapshot(mapper: &Mapper2d) -> Snapshot {
    let (grid, time) = map_and_time(mapper);
    (grid, Some(time))
}

/// The mapper's current trinary map.
fn trinary(mapper: &Mapper2d) -> TrinaryGrid {
    mapper.render().to_trinary(&mapper.config().thresholds())
}

/// A trajectory as (stamp, pose) pairs.
pub fn stamped(traj: &Trajectory) -> Vec<(f64, ogm::Pose2)> {
    traj.stamps
        .iter()
        .copied()
        .zip(traj.poses.iter().copied())
        .collect()
}

/// Writes the run's map files into `out` ([`write_map_files`]); returns the map and its time
/// channel.
pub fn write_outputs(
    run: &ScanRun,
    out: &Path,
) -> Result<(TrinaryGrid, Option<ProbGrid>), ScanRunError> {
    let (grid, time) = write_map_files(&run.mapper, out)?;
    Ok((grid, Some(time)))
}

/// Writes a mapper's `map.yaml/.pgm`, `map.time.png`, `map.png` (the path drawn on the map)
/// and `trajectory.csv/.tum` into `out` (the 2-D and the 3-D runs alike); returns the map and
/// its time channel.
pub fn write_map_files(
    mapper: &Mapper2d,
    out: &Path,
) -> Result<(TrinaryGrid, ProbGrid), OutputError> {
    let err = OutputError::new;
    std::fs::create_dir_all(out).map_err(|e| err(out, &e))?;
    let (grid, time) = map_and_time(mapper);
    let traj = mapper.trajectory();
    let p = out.join("map.yaml");
    save_map(&p, &grid, &SaveOptions::default()).map_err(|e| err(&p, &e))?;
    let p = ogm::io::time_path_for(&p);
    ogm::io::encode_time_png(&p, &time)
        .map_err(|e| err(&p, &e))
        .and_then(|b| write_atomic(&p, &b).map_err(|e| err(&p, &e)))?;
    let path: Vec<(f64, f64)> = traj.poses.iter().map(|p| (p.x, p.y)).collect();
    let p = out.join("map.png");
    write_png_preview(
        &p,
        &grid,
        &[Overlay::Polyline {
            points: path,
            color: [220, 30, 30],
        }],
    )
    .map_err(|e| err(&p, &e))?;
    for (name, text) in [
        ("trajectory.csv", traj.to_csv()),
        ("trajectory.tum", traj.to_tum()),
    ] {
        let p = out.join(name);
        write_atomic(&p, text.as_bytes()).map_err(|e| err(&p, &e))?;
    }
    Ok((grid, time))
}

/// `report.json` of a scan run. What the binary adds (the recording's summary, scores against
/// a reference or a plan, the relation benchmark) stays untyped JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScanRunReport {
    pub log: String,
    pub scans: usize,
    pub nodes: usize,
    pub submaps: usize,
    pub loop_searches: usize,
    pub loop_constraints: usize,
    pub log_duration_s: f64,
    pub processing_s: f64,
    pub realtime_factor: f64,
    /// The odometry noise added to a corrected log (`--add-odometry-noise`), if any.
    pub odometry_noise: Option<OdometryNoise>,
    /// What the recording reader noted (ROS recordings only).
    pub recording: Option<serde_json::Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<GroundTruth>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relations: Option<serde_json::Value>,
}

impl ScanRunReport {
    /// The run's own figures; `log` names the input.
    pub fn new(run: &ScanRun, log: &Path) -> ScanRunReport {
        let stats = run.mapper.stats();
        ScanRunReport {
            log: log.display().to_string(),
            scans: stats.scans_seen,
            nodes: stats.nodes,
            submaps: stats.submaps,
            loop_searches: stats.loop_searches,
            loop_constraints: stats.loop_constraints,
            log_duration_s: run.log_seconds,
            processing_s: run.seconds,
            realtime_factor: run.log_seconds / run.seconds.max(1e-9),
            ..ScanRunReport::default()
        }
    }
}

/// A run scored against the truth (`map --reference`, `--truth`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub ate: AteSummary,
    /// The maps against the true map, placed with the ATE's alignment (with `--truth`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub truth: Option<PlanScores>,
}

/// [`crate::metrics::ate`]'s figures (m, °; the alignment as x, y, yaw).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AteSummary {
    pub pairs: usize,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    pub max: f64,
    pub rot_rmse_deg: f64,
    pub alignment: [f64; 3],
}

/// The raw and the cleaned map against the true map `map`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanScores {
    pub map: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub raw: Option<MapScores>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clean: Option<MapScores>,
}

/// One map's scores against the truth ([`ogm::metrics::MapMetrics`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapScores {
    pub occupied_iou: f64,
    pub free_iou: f64,
    pub wall_f1: f64,
    pub accuracy: f64,
    pub scored_cells: u64,
}

impl From<&ogm::metrics::MapMetrics> for MapScores {
    fn from(m: &ogm::metrics::MapMetrics) -> MapScores {
        MapScores {
            occupied_iou: m.occupied.iou,
            free_iou: m.free.iou,
            wall_f1: m.boundary.f1,
            accuracy: m.accuracy,
            scored_cells: m.scored_cells,
        }
    }
}
