//! Diagnose local SLAM on Intel: per node, the error of the local-SLAM increment against the
//! GMapping-corrected increment, and how far matching moved the scan from the odometry guess.
//! Prints the nodes whose increment is off by more than the thresholds, and the final score.
//!
//! `cargo run --release -p slam --example diag_intel -- [SEED] [LOOP_CLOSURE(0|1)] [RESCUE_MIN_SCORE] [RESCUE_MIN_GAIN] [LOG]`
//! (with LOG, e.g. the bundled `slam/data/intel_head150.gfs.log`, the ATE against its
//! corrected poses is printed instead of the relation score)
use std::path::PathBuf;

use ogm::wrap_angle;
use slam::metrics::{ate, read_relations, relations_error};
use slam::{INTEL_GFS_TO_UNIX, Mapper2d, MapperConfig, Trajectory};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let data = root.join("../shared/data/real/carmen");
    let mut cfg = MapperConfig::load(&root.join("configs/slam/carmen.json"))?;
    if let Some(l) = args.get(2) {
        cfg.loop_closure.enabled = l == "1";
    }
    if let Some(r) = args.get(3) {
        cfg.rescue_min_score = r.parse()?;
    }
    if let Some(g) = args.get(4) {
        cfg.rescue_min_gain = g.parse()?;
    }
    let log_path = args
        .get(5)
        .map(PathBuf::from)
        .unwrap_or(data.join("intel.gfs.log"));
    let noise = common::with_seed(cfg.odometry_noise, args.get(1))?;
    let (scans, truth) = common::noisy_log(&log_path, &noise)?;
    let mut mapper = Mapper2d::new(cfg);
    let node_truth: Vec<_> = common::insert_all(&mut mapper, &scans)
        .into_iter()
        .map(|i| (truth[i], scans[i].odom))
        .collect();
    mapper.finish();
    let nodes = mapper.nodes();
    for i in 1..nodes.len() {
        let est = nodes[i - 1].local.inverse().compose(&nodes[i].local);
        let tru = node_truth[i - 1].0.inverse().compose(&node_truth[i].0);
        let odo = node_truth[i - 1].1.inverse().compose(&node_truth[i].1);
        let et = (est.x - tru.x).hypot(est.y - tru.y);
        let er = wrap_angle(est.yaw - tru.yaw).abs().to_degrees();
        let ot = (odo.x - tru.x).hypot(odo.y - tru.y);
        let or = wrap_angle(odo.yaw - tru.yaw).abs().to_degrees();
        if et > 0.1 || er > 2.0 {
            println!(
                "node {i:4} t={:.1}: local err {et:.3} m {er:.2}°, odometry err {ot:.3} m {or:.2}°, step {:.2} m {:.1}°, score {:.3}{}",
                nodes[i].timestamp,
                tru.x.hypot(tru.y),
                tru.yaw.to_degrees(),
                nodes[i].match_score,
                if nodes[i].rescued { " (rescued)" } else { "" }
            );
        }
    }
    let mut scores: Vec<f64> = nodes.iter().skip(1).map(|n| n.match_score).collect();
    scores.sort_by(f64::total_cmp);
    let q = |f: f64| scores[((scores.len() - 1) as f64 * f) as usize];
    println!(
        "scores: min {:.3} p1 {:.3} p5 {:.3} p25 {:.3} p50 {:.3}; rescued {}",
        q(0.0),
        q(0.01),
        q(0.05),
        q(0.25),
        q(0.5),
        nodes.iter().filter(|n| n.rescued).count()
    );
    if args.get(5).is_some() {
        let reference = Trajectory::new(
            scans
                .iter()
                .zip(&truth)
                .map(|(s, t)| (s.timestamp, *t))
                .collect(),
        );
        let odom = Trajectory::new(scans.iter().map(|s| (s.timestamp, s.odom)).collect());
        let a = ate(&mapper.trajectory(), &reference, 1e-6)?;
        let o = ate(&odom, &reference, 1e-6)?;
        println!(
            "ATE rmse mapper {:.4} m, noisy odometry {:.4} m",
            a.rmse, o.rmse
        );
        return Ok(());
    }
    let rels = read_relations(&data.join("intel.relations"))?;
    let r = relations_error(&rels, &mapper.trajectory(), INTEL_GFS_TO_UNIX, 0.006)?;
    println!(
        "seed {}: {:.4} m, {:.3}°",
        noise.seed, r.abs_trans, r.abs_rot_deg
    );
    Ok(())
}
