//! `ganslam map LOG --config configs/slam/carmen.json --out MAPDIR [--model GENERATOR]`: run the
//! 2-D mapper over a CARMEN log or a ROS recording (ROS 1 `.bag`, ROS 2 bag folder or `.db3`,
//! MCAP; recognised by content, see `slam::recording`) and write the raw map (map_server PGM+YAML), a PNG with the
//! trajectory, the trajectory as CSV and TUM, and with `--model` the GAN-cleaned map (cleaned on
//! a background thread every `--clean-every` nodes, and once at the end).
//! With `--relations` it also scores the trajectory and prints the accuracy/speed table; with
//! `--reference` (a true trajectory) the ATE, and with `--truth` (a true map, e.g. from
//! `ganslam simulate-3d`) the raw and cleaned maps' IoUs and wall F1 after that alignment.
//! With `--mcap OUT.mcap` the run is also written as a ROS 2 MCAP for Foxglove / `ros2 bag play`.
use std::path::{Path, PathBuf};

use anyhow::Context;
use ogm::io::{Overlay, load_map, write_atomic, write_png_preview};
use ogm::metrics::MetricsOptions;
use ogm::{ProbGrid, TrinaryGrid};
use slam::metrics::{ate, map_vs_truth, read_relations, relations_error};
use slam::recording::mcap_out::McapRun;
use slam::scan_run::{
    self, AteSummary, GroundTruth, MapScores, PlanScores, ScanRunReport, Watchers,
};
use slam::{BackgroundCleaner, MapperConfig, ReadOptions, RecordingOptions, Trajectory};

use crate::progress;

/// The mapper preset for laser scans (CARMEN logs, LaserScan recordings).
const SCAN_PRESET: &str = "configs/slam/carmen.json";
/// The preset for 3-D clouds (a cloud folder, PointCloud2 recordings).
const CLOUD_PRESET: &str = "configs/slam/vlp16.json";

#[derive(clap::Args)]
pub struct Args {
    /// CARMEN log (.log/.clf, plain or gzip), ROS 1 bag, ROS 2 bag (folder or .db3), MCAP, or a
    /// folder of 3-D point clouds.
    log: PathBuf,
    /// Mapper config (JSON; missing keys take defaults). Without it the preset follows the
    /// input: `configs/slam/carmen.json` for laser scans, `configs/slam/vlp16.json` for 3-D
    /// clouds.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder (created; an existing one must be a `map` output).
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
    /// GAN generator (burnpack with its .json) for the cleaned map.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Clean the current map in the background every N nodes (0: only at the end).
    #[arg(long, default_value_t = 100)]
    clean_every: usize,
    /// The log's poses are corrected (e.g. intel.gfs.log): replace the odometry by the corrected
    /// motion perturbed with the seeded α1..α4 noise model of the config's `odometry_noise`.
    #[arg(long)]
    add_odometry_noise: bool,
    /// Seed of the odometry noise (overrides the config).
    #[arg(long)]
    noise_seed: Option<u64>,
    /// Use only the first N scans.
    #[arg(long)]
    limit: Option<usize>,
    /// Kümmerle relations file to score the result on (prints the benchmark table).
    #[arg(long)]
    relations: Option<PathBuf>,
    /// Seconds added to log timestamps to reach the relations' clock (Intel gfs: 976052857.337).
    #[arg(long, default_value_t = 0.0)]
    time_offset: f64,
    /// Timestamp matching tolerance (s).
    #[arg(long, default_value_t = 0.006)]
    tolerance: f64,
    /// True trajectory (TUM, CSV or CARMEN log): prints the ATE after SE(2) alignment.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// True map (map_server YAML in the reference's frame, e.g. `truth.yaml` of
    /// `simulate-3d`): scores the raw and cleaned maps on its known cells, placed with the ATE's
    /// alignment. Needs --reference.
    #[arg(long, requires = "reference")]
    truth: Option<PathBuf>,
    /// Recordings: the sensor_msgs/LaserScan topic (default: the only one, or /scan).
    #[arg(long)]
    scan_topic: Option<String>,
    /// Recordings: the nav_msgs/Odometry topic (default /odom, or the only one; else /tf).
    #[arg(long)]
    odom_topic: Option<String>,
    /// Recordings: odometry from the /tf edge ODOM_FRAME → --base-frame (default odom).
    #[arg(long)]
    odom_frame: Option<String>,
    /// Recordings: the robot's base frame (default: the odometry's child frame, or base_link).
    #[arg(long)]
    base_frame: Option<String>,
    /// Also write the run as a ROS 2 MCAP: /map, /map_clean, /scan, /tf, /tf_static, /path.
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// With --mcap: publish /map every N mapper nodes (and at the end).
    #[arg(long, default_value_t = 25)]
    mcap_map_every: usize,
    /// Recordings: map this sensor_msgs/PointCloud2 topic through the 3-D front end (default:
    /// the only PointCloud2 topic of a recording without a LaserScan topic).
    #[arg(long)]
    cloud_topic: Option<String>,
    /// Also write the vector floor plan (plan.geojson, plan.svg, plan.dxf) of the cleaned map
    /// (of the map without --model) into OUT/vector/.
    #[arg(long)]
    vector: bool,
}

/// `--vector`: the vector plan of the run's final map, the cleaned one when there is one.
fn write_vector(args: &Args) -> anyhow::Result<()> {
    if !args.vector {
        return Ok(());
    }
    let cleaned = args.out.join("map_clean.yaml");
    let map = if args.model.is_some() && cleaned.exists() {
        cleaned
    } else {
        args.out.join("map.yaml")
    };
    super::vectorize::vectorize_cleaned(&map, 0.05, &args.out.join("vector"))
}

/// Scans to map, from a CARMEN log or a ROS recording, with the laser's mounting on the robot
/// (identity for CARMEN, whose poses are laser poses) and what the reader noted.
struct Input {
    scans: Vec<slam::LaserScan>,
    base_from_laser: ogm::Pose2,
    summary: Option<serde_json::Value>,
}

/// What `--log` holds: a CARMEN log, a recording's scans, or 3-D clouds (a folder of cloud
/// files, or a recording's PointCloud2 messages). A recording is read once here.
enum Source {
    Carmen,
    Scans(slam::Recording),
    CloudFolder,
    CloudRecording(slam::recording::CloudRecording),
}

fn source(args: &Args) -> anyhow::Result<Source> {
    if !slam::recording::is_recording(&args.log) {
        return Ok(if args.log.is_dir() {
            Source::CloudFolder
        } else {
            Source::Carmen
        });
    }
    let opts = RecordingOptions {
        scan_topic: args.scan_topic.clone(),
        odom_topic: args.odom_topic.clone(),
        odom_frame: args.odom_frame.clone(),
        base_frame: args.base_frame.clone(),
    };
    Ok(
        match slam::recording::read_mappable(&args.log, &opts, args.cloud_topic.as_deref())? {
            slam::recording::Mappable::Scans(r) => Source::Scans(r),
            slam::recording::Mappable::Clouds(c) => Source::CloudRecording(c),
        },
    )
}

/// The scans of a CARMEN log (`rec` None) or of a recording.
fn read_input(args: &Args, rec: Option<slam::Recording>) -> anyhow::Result<Input> {
    let Some(rec) = rec else {
        let log = slam::read_log(&args.log, &ReadOptions::default())?;
        return Ok(Input {
            scans: log.scans,
            base_from_laser: ogm::Pose2::default(),
            summary: None,
        });
    };
    for w in &rec.warnings {
        eprintln!("warning: {}: {w}", args.log.display());
    }
    let odometry = match &rec.odometry {
        slam::recording::OdometrySource::Topic(t) => t.clone(),
        slam::recording::OdometrySource::Tf => {
            format!("/tf {} → {}", rec.odom_frame, rec.base_frame)
        }
    };
    eprintln!(
        "{}: {:?}, {} scans from {} ({} without odometry left out), odometry {odometry}, laser {} at ({:.3}, {:.3}, {:.1}°) on {}",
        args.log.display(),
        rec.format,
        rec.scans.len(),
        rec.scan_topic,
        rec.scans_without_odometry,
        rec.laser_frame,
        rec.base_from_laser.x,
        rec.base_from_laser.y,
        rec.base_from_laser.yaw.to_degrees(),
        rec.base_frame
    );
    let summary = serde_json::json!({
        "format": format!("{:?}", rec.format), "scan_topic": rec.scan_topic, "odometry": odometry,
        "base_frame": rec.base_frame, "laser_frame": rec.laser_frame,
        "base_from_laser": [rec.base_from_laser.x, rec.base_from_laser.y, rec.base_from_laser.yaw],
        "scans_without_odometry": rec.scans_without_odometry, "warnings": rec.warnings,
    });
    Ok(Input {
        scans: rec.scans,
        base_from_laser: rec.base_from_laser,
        summary: Some(summary),
    })
}

/// The GAN as the mapper's cleaning stage (`slam` itself knows no network).
struct GanCleaner(gan::Cleaner);

impl slam::cleaning::MapCleaner for GanCleaner {
    fn clean(&self, grid: &TrinaryGrid, time: Option<&ProbGrid>) -> TrinaryGrid {
        self.0.clean_timed(grid, time)
    }
}

/// The mapper's background cleaner with the generator `model`, loaded on the cleaner's thread.
fn spawn_cleaner(model: &Path, out: &Path) -> BackgroundCleaner {
    let model = model.to_path_buf();
    BackgroundCleaner::spawn(
        move || {
            gan::Cleaner::load(&model, &gan::default_device())
                .map(GanCleaner)
                .map_err(|e| format!("the generator {}: {e}", model.display()))
        },
        out,
    )
}

/// `--reference` / `--truth`: the ATE of `traj`, and the raw map `grid` (and the cleaned map,
/// if any) against the true map; printed, pictured (`map_on_truth.png`,
/// `map_clean_on_truth.png`), and returned for `report.json`.
fn score_against_truth(
    args: &Args,
    traj: &Trajectory,
    grid: &TrinaryGrid,
    clean: Option<&TrinaryGrid>,
) -> anyhow::Result<Option<GroundTruth>> {
    let Some(reference_path) = &args.reference else {
        return Ok(None);
    };
    let reference = Trajectory::read(reference_path)?;
    let a = ate(traj, &reference, args.tolerance)
        .with_context(|| format!("ATE against {}", reference_path.display()))?;
    println!(
        "ATE after SE(2) alignment over {} poses: rmse {:.4} m, mean {:.4}, max {:.4}, heading rmse {:.3}°",
        a.pairs, a.rmse, a.mean, a.max, a.rot_rmse_deg
    );
    let mut out = GroundTruth {
        ate: AteSummary {
            pairs: a.pairs,
            rmse: a.rmse,
            mean: a.mean,
            median: a.median,
            max: a.max,
            rot_rmse_deg: a.rot_rmse_deg,
            alignment: [a.alignment.x, a.alignment.y, a.alignment.yaw],
        },
        truth: None,
    };
    let Some(truth_path) = &args.truth else {
        return Ok(Some(out));
    };
    let truth = load_map(truth_path)?.to_trinary();
    // The truth's walls, drawn in red over each placed map.
    let walls = [Overlay::Points {
        points: truth
            .iter_cells()
            .filter(|(_, c)| **c == ogm::Cell::Occupied)
            .map(|((ix, iy), _)| truth.meta().cell_center(ix, iy))
            .collect(),
        color: [220, 30, 30],
        radius: 0,
    }];
    println!(
        "| map vs {} | occupied IoU | free IoU | wall F1 (1 cell) |",
        truth_path.display()
    );
    println!("|---|---|---|---|");
    let mut scores = PlanScores {
        map: truth_path.display().to_string(),
        ..PlanScores::default()
    };
    for (slot, label, map, png) in [
        (&mut scores.raw, "raw", Some(grid), "map_on_truth.png"),
        (
            &mut scores.clean,
            "cleaned",
            clean,
            "map_clean_on_truth.png",
        ),
    ] {
        let Some(map) = map else { continue };
        let (m, placed) = map_vs_truth(map, &truth, &a.alignment, &MetricsOptions::default())
            .with_context(|| format!("scoring the {label} map against {}", truth_path.display()))?;
        println!(
            "| {label} | {:.3} | {:.3} | {:.3} |",
            m.occupied.iou, m.free.iou, m.boundary.f1
        );
        *slot = Some(MapScores::from(&m));
        write_png_preview(args.out.join(png), &placed, &walls)?;
    }
    out.truth = Some(scores);
    Ok(Some(out))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    // Fail before mapping, not after, when a file to score against is missing.
    for p in args.reference.iter().chain(&args.truth) {
        anyhow::ensure!(p.is_file(), "{}: no such file", p.display());
    }
    let _out = crate::cmd::claim_out(&args.out, "map", args.force)?;
    let recording = match source(&args)? {
        Source::CloudFolder => return map_clouds(&args, None),
        Source::CloudRecording(c) => return map_clouds(&args, Some(c)),
        Source::Scans(r) => Some(r),
        Source::Carmen => None,
    };
    let cfg = MapperConfig::load(args.config.as_deref().unwrap_or(Path::new(SCAN_PRESET)))?;
    let mut noise = cfg.odometry_noise;
    if let Some(s) = args.noise_seed {
        noise.seed = s;
    }
    let input = read_input(&args, recording)?;
    let mut scans = input.scans;
    if let Some(n) = args.limit {
        scans.truncate(n);
    }
    anyhow::ensure!(!scans.is_empty(), "{}: no laser scans", args.log.display());
    let reach = cfg.max_range.max(cfg.max_free_ray) + 1.0;
    slam::carmen::check_extent(&scans, cfg.resolution, reach, &args.log)?;
    if args.add_odometry_noise {
        noise.perturb_scans(&mut scans);
    }

    // The cleaner lives on its own thread (it loads the model there); the hot path only
    // `try_send`s a snapshot, dropping it when the cleaner is still busy.
    let cleaner = args.model.as_ref().map(|m| spawn_cleaner(m, &args.out));
    let mut mcap = match &args.mcap {
        Some(p) => Some(McapRun::new(p, input.base_from_laser, scans[0].timestamp)?),
        None => None,
    };
    let pb = progress::bar(scans.len() as u64, "scans");
    let watchers = Watchers {
        cleaner: cleaner.as_ref(),
        clean_every: args.clean_every,
        mcap: mcap.as_mut(),
        mcap_map_every: args.mcap_map_every,
    };
    let run = scan_run::map_scans(&scans, &cfg, watchers, &mut || pb.inc(1))?;
    pb.finish_and_clear();
    let (stats, map_s) = (run.mapper.stats(), run.seconds);

    let (grid, time) = scan_run::write_outputs(&run, &args.out)?;
    let traj = run.mapper.trajectory();
    eprintln!(
        "mapped {} scans → {} nodes, {} submaps, {} loop closures ({} searches) in {:.2} s; map {}×{} at {} m",
        stats.scans_seen,
        stats.nodes,
        stats.submaps,
        stats.loop_constraints,
        stats.loop_searches,
        map_s,
        grid.width(),
        grid.height(),
        cfg.resolution
    );
    let clean = match cleaner {
        Some(c) => c.finish((grid.clone(), time))?,
        None => None,
    };
    if let Some(mut m) = mcap {
        let end = scans.last().map_or(0.0, |s| s.timestamp);
        m.map(end, &grid, false)?;
        if let Some(c) = &clean {
            m.map(end, c, true)?;
        }
        m.path_of_laser(end, &scan_run::stamped(&traj))?;
        m.finish()?;
    }
    let mut report = ScanRunReport {
        odometry_noise: args.add_odometry_noise.then_some(noise),
        recording: input.summary,
        ..ScanRunReport::new(&run, &args.log)
    };
    report.ground_truth = score_against_truth(&args, &traj, &grid, clean.as_ref())?;
    if let Some(rel) = &args.relations {
        let rels = read_relations(rel)?;
        let r = relations_error(&rels, &traj, args.time_offset, args.tolerance)?;
        let odom = slam::Trajectory::new(scans.iter().map(|s| (s.timestamp, s.odom)).collect());
        let o = relations_error(&rels, &odom, args.time_offset, args.tolerance).ok();
        println!(
            "| Intel-style benchmark ({} of {} relations) | abs trans (m) | abs rot (°) |",
            r.matched, r.total
        );
        println!("|---|---|---|");
        if let Some(o) = &o {
            println!(
                "| input odometry | {:.4} | {:.3} |",
                o.abs_trans, o.abs_rot_deg
            );
        }
        println!(
            "| ganslam map | {:.4} | {:.3} |",
            r.abs_trans, r.abs_rot_deg
        );
        println!(
            "| speed | {:.2} s for {:.0} s of log: {:.0}× real time ({} threads) | |",
            map_s,
            report.log_duration_s,
            report.realtime_factor,
            rayon::current_num_threads()
        );
        println!("(published figures for comparison: docs/benchmarks/mapper.md)");
        report.relations = Some(serde_json::json!({
            "matched": r.matched, "total": r.total,
            "abs_trans_mean": r.abs_trans.mean, "abs_trans_std": r.abs_trans.std,
            "abs_rot_deg_mean": r.abs_rot_deg.mean, "abs_rot_deg_std": r.abs_rot_deg.std,
            "sq_trans_mean": r.sq_trans.mean, "sq_rot_deg_mean": r.sq_rot_deg.mean,
            "odometry_abs_trans_mean": o.as_ref().map(|o| o.abs_trans.mean),
        }));
    }
    write_atomic(
        args.out.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    write_vector(&args)
}

/// 3-D point clouds (a folder of cloud files, or a recording's PointCloud2 messages): the lidar3d
/// front end (DLO odometry → LaserScans) into the same 2-D mapper (the README). Without
/// `--config` the 3-D preset is used.
fn map_clouds(
    args: &Args,
    recording: Option<slam::recording::CloudRecording>,
) -> anyhow::Result<()> {
    use slam::lidar3d::pipeline;
    let cfg =
        pipeline::CloudMapConfig::load(args.config.as_deref().unwrap_or(Path::new(CLOUD_PRESET)))?;
    let pb = progress::bar(0, "clouds");
    let mut on_scan = |i: usize, n: usize| {
        pb.set_length(n as u64);
        pb.set_position(i as u64);
    };
    let run = if let Some(rec) = recording {
        for w in &rec.warnings {
            eprintln!("warning: {w}");
        }
        let mut clouds = rec.clouds;
        clouds.truncate(args.limit.unwrap_or(usize::MAX));
        let frames = (0..clouds.len())
            .map(|i| slam::lidar3d::io::Frame {
                path: PathBuf::from(format!("{}#{}[{i}]", args.log.display(), rec.topic)),
                stamp: clouds[i].0,
            })
            .collect();
        let mut points = clouds.into_iter().map(|c| c.1);
        pipeline::map_frames(
            frames,
            &cfg,
            &mut |_| Ok(points.next().unwrap_or_default()),
            &mut on_scan,
        )?
    } else {
        pipeline::map_folder(&args.log, &cfg, args.limit, &mut on_scan)?
    };
    pb.finish_and_clear();
    let (grid, time) = pipeline::write_outputs(&run, &cfg, &args.log, &args.out)?;
    let n = run.stats.len().max(1) as f64;
    eprintln!(
        "mapped {} clouds ({:.0} → {:.0} points after crop and voxel grid on average), {} keyframes, {:.1} ms/scan odometry, {:.2} s total; map {}×{}",
        run.stats.len(),
        run.stats.iter().map(|s| s.raw_points as f64).sum::<f64>() / n,
        run.stats
            .iter()
            .map(|s| s.filtered_points as f64)
            .sum::<f64>()
            / n,
        run.stats.last().map_or(0, |s| s.keyframes),
        run.stats.iter().map(|s| s.seconds).sum::<f64>() * 1e3 / n,
        run.seconds,
        grid.width(),
        grid.height()
    );
    let clean = match &args.model {
        Some(model) => spawn_cleaner(model, &args.out).finish((grid.clone(), Some(time)))?,
        None => None,
    };
    if let Some(t) = score_against_truth(args, &run.mapper.trajectory(), &grid, clean.as_ref())? {
        // The pipeline wrote report.json; add the scores to it.
        let path = args.out.join("report.json");
        let mut report: pipeline::CloudRunReport = serde_json::from_slice(
            &std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?,
        )?;
        report.ground_truth = Some(t);
        write_atomic(&path, serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    write_vector(args)
}
