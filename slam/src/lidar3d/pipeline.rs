//! Folder of clouds → DLO odometry → LaserScans → the 2-D mapper ([`crate::Mapper2d`]) → map
//! files. This is what `ganslam map CLOUDS_DIR --config configs/slam/vlp16.json` runs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Isometry3;
use ogm::io::write_atomic;
use ogm::{ProbGrid, TrinaryGrid};
use serde::{Deserialize, Serialize};

use super::config::Lidar3dConfig;
use super::io::{CloudError, Frame, list_sequence, read_cloud};
use super::odometry::{FrameStats, Odometry, OdometryError};
use super::scan2d::{cloud_to_scan, level_rotation, project_pose};
use crate::scan_run::{GroundTruth, OutputError, write_map_files};
use crate::{LaserScan, Mapper2d, MapperConfig};

/// The preset file: `{"comment": …, "lidar3d": {…}, "mapper": {…}}`, each section optional
/// (defaults in [`Lidar3dConfig`] and [`MapperConfig`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CloudMapConfig {
    pub comment: String,
    pub lidar3d: Lidar3dConfig,
    pub mapper: MapperConfig,
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Cloud(#[from] CloudError),
    #[error("{path}: {msg}")]
    Config { path: PathBuf, msg: String },
    #[error("{path}: {source}")]
    Odometry {
        path: PathBuf,
        source: OdometryError,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
}

impl CloudMapConfig {
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        let cerr = |msg: String| PipelineError::Config {
            path: path.to_path_buf(),
            msg,
        };
        let text = std::fs::read_to_string(path).map_err(|e| cerr(format!("cannot read: {e}")))?;
        let cfg: CloudMapConfig = serde_json::from_str(&text).map_err(|e| {
            cerr(format!(
                "line {}, column {}: {e} (expected a 3-D mapper preset with optional \"lidar3d\" and \"mapper\" sections, like configs/slam/vlp16.json)",
                e.line(),
                e.column()
            ))
        })?;
        cfg.mapper
            .validate()
            .map_err(|m| cerr(format!("mapper: {m}")))?;
        // 0 disables a voxel filter; a positive size below 1 cm would key more voxels than points.
        let voxel = |v: f64| v == 0.0 || (0.01..=10.0).contains(&v);
        if !(voxel(cfg.lidar3d.odometry.scan_voxel) && voxel(cfg.lidar3d.odometry.submap_voxel)) {
            return Err(cerr(format!(
                "lidar3d.odometry: voxel sizes must be 0 (off) or 0.01 to 10 m, found scan_voxel {} and submap_voxel {}",
                cfg.lidar3d.odometry.scan_voxel, cfg.lidar3d.odometry.submap_voxel
            )));
        }
        if !(1..=100_000).contains(&cfg.lidar3d.scan.bins)
            || cfg.lidar3d.scan.z_min.is_nan()
            || cfg.lidar3d.scan.z_max.is_nan()
            || cfg.lidar3d.scan.z_min > cfg.lidar3d.scan.z_max
        {
            return Err(cerr(
                "lidar3d.scan: need 1 ≤ bins ≤ 100000 and z_min ≤ z_max".into(),
            ));
        }
        Ok(cfg)
    }
}

/// The result of a folder run.
pub struct CloudRun {
    pub frames: Vec<Frame>,
    pub stats: Vec<FrameStats>,
    /// DLO poses (`world_from_sensor`, first scan = identity), one per frame.
    pub poses: Vec<Isometry3<f64>>,
    pub mapper: Mapper2d,
    pub seconds: f64,
}

/// Turns one cloud at its DLO pose into the 2-D mapper's `LaserScan` (bin centres as beam
/// angles). Only a bin whose band points all lay beyond `range_max` is a "no return" (a free ray
/// in the mapper); a bin with nothing in the band, or only points closer than `range_min`, is
/// NaN: no update at all. A 3-D sensor leaves a bin empty mostly where a surface is closer than
/// its own minimum range (a robot passing a wall or a door frame blanks a whole sector), and a
/// free ray there would clear space straight through the wall.
pub fn to_laser_scan(
    points: &[[f32; 3]],
    world_from_sensor: &Isometry3<f64>,
    cfg: &Lidar3dConfig,
    stamp: f64,
) -> LaserScan {
    let s = cloud_to_scan(points, &level_rotation(world_from_sensor), &cfg.scan);
    let no_return = cfg.scan.range_max as f32 + 1.0;
    LaserScan {
        ranges: s
            .ranges
            .iter()
            .map(|&r| {
                if r.is_finite() {
                    r
                } else if r == f32::INFINITY {
                    no_return
                } else {
                    f32::NAN
                }
            })
            .collect(),
        angle_min: s.angle_min + 0.5 * s.angle_increment,
        angle_increment: s.angle_increment,
        range_max: no_return as f64,
        timestamp: stamp,
        odom: project_pose(world_from_sensor),
    }
}

/// Runs the whole front end over `dir`. `on_scan(done, total)` reports progress.
pub fn map_folder(
    dir: &Path,
    cfg: &CloudMapConfig,
    limit: Option<usize>,
    on_scan: &mut dyn FnMut(usize, usize),
) -> Result<CloudRun, PipelineError> {
    let mut frames = list_sequence(dir, cfg.lidar3d.default_period)?;
    if let Some(n) = limit {
        frames.truncate(n);
    }
    map_frames(
        frames,
        cfg,
        &mut |f: &Frame| Ok(read_cloud(&f.path)?),
        on_scan,
    )
}

/// Where each frame's cloud comes from: a file, a recording's message.
pub type CloudSource<'a> = dyn FnMut(&Frame) -> Result<Vec<[f32; 3]>, PipelineError> + 'a;

/// Runs the whole front end over `frames`, each cloud from `read` (a file, a recording's
/// message). `on_scan(done, total)` reports progress.
pub fn map_frames(
    frames: Vec<Frame>,
    cfg: &CloudMapConfig,
    read: &mut CloudSource,
    on_scan: &mut dyn FnMut(usize, usize),
) -> Result<CloudRun, PipelineError> {
    let t0 = Instant::now();
    let mut odo = Odometry::new(cfg.lidar3d.odometry.clone());
    let mut mapper = Mapper2d::new(cfg.mapper.clone());
    let mut stats = Vec::with_capacity(frames.len());
    let mut poses = Vec::with_capacity(frames.len());
    for (i, f) in frames.iter().enumerate() {
        let cloud = read(f)?;
        let s = odo
            .process(&cloud)
            .map_err(|source| PipelineError::Odometry {
                path: f.path.clone(),
                source,
            })?;
        let scan = to_laser_scan(&cloud, &s.world_from_sensor, &cfg.lidar3d, f.stamp);
        mapper.insert(&scan, scan.odom);
        poses.push(s.world_from_sensor);
        stats.push(s);
        on_scan(i + 1, frames.len());
    }
    mapper.finish();
    Ok(CloudRun {
        frames,
        stats,
        poses,
        mapper,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// TUM lines `t x y z qx qy qz qw` of the 6-DoF DLO trajectory.
pub fn tum_3d(frames: &[Frame], poses: &[Isometry3<f64>]) -> String {
    let mut s = String::from("# timestamp x y z qx qy qz qw (DLO odometry, world_from_sensor)\n");
    for (f, p) in frames.iter().zip(poses) {
        let t = p.translation.vector;
        let q = p.rotation;
        s.push_str(&format!(
            "{:.6} {:.6} {:.6} {:.6} {:.9} {:.9} {:.9} {:.9}\n",
            f.stamp, t.x, t.y, t.z, q.i, q.j, q.k, q.w
        ));
    }
    s
}

/// Writes `map.yaml/.pgm`, `map.png` (trajectory overlay), `trajectory.csv/.tum` (2-D, after
/// the back end), `odometry3d.tum` (DLO), `report.json` and `map.time.png`; returns the trinary map and its
/// time channel.
pub fn write_outputs(
    run: &CloudRun,
    cfg: &CloudMapConfig,
    dir: &Path,
    out: &Path,
) -> Result<(TrinaryGrid, ProbGrid), PipelineError> {
    let oerr = OutputError::new;
    let (grid, time) = write_map_files(&run.mapper, out)?;
    let p = out.join("odometry3d.tum");
    write_atomic(&p, tum_3d(&run.frames, &run.poses).as_bytes()).map_err(|e| oerr(&p, &e))?;
    let n = run.stats.len().max(1) as f64;
    let mean = |f: &dyn Fn(&FrameStats) -> f64| run.stats.iter().map(f).sum::<f64>() / n;
    let report = CloudRunReport {
        input: dir.display().to_string(),
        frames: run.stats.len(),
        registered: run.stats.iter().filter(|s| s.registered).count(),
        keyframes: run.stats.last().map(|s| s.keyframes),
        mean_points: MeanPoints {
            raw: mean(&|s| s.raw_points as f64),
            cropped: mean(&|s| s.cropped_points as f64),
            voxelised: mean(&|s| s.filtered_points as f64),
        },
        mean_odometry_ms: mean(&|s| s.seconds * 1e3),
        processing_s: run.seconds,
        duration_s: run.frames.last().map(|f| f.stamp).unwrap_or(0.0)
            - run.frames.first().map(|f| f.stamp).unwrap_or(0.0),
        map: MapSize {
            width: grid.width(),
            height: grid.height(),
            resolution: cfg.mapper.resolution,
        },
        ground_truth: None,
    };
    let p = out.join("report.json");
    let text = serde_json::to_string_pretty(&report).map_err(|e| oerr(&p, &e))?;
    write_atomic(&p, text.as_bytes()).map_err(|e| oerr(&p, &e))?;
    Ok((grid, time))
}

/// `report.json` of a cloud run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CloudRunReport {
    pub input: String,
    pub frames: usize,
    pub registered: usize,
    pub keyframes: Option<usize>,
    pub mean_points: MeanPoints,
    pub mean_odometry_ms: f64,
    pub processing_s: f64,
    pub duration_s: f64,
    pub map: MapSize,
    /// Scores against the truth, added by `ganslam map --reference/--truth`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<GroundTruth>,
}

/// Mean points per cloud through the filters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanPoints {
    pub raw: f64,
    pub cropped: f64,
    pub voxelised: f64,
}

/// The map's size in cells and its resolution (m).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapSize {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
}
