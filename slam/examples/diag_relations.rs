//! Per-relation errors on Intel: for each of the matchable Kümmerle relations, the node
//! indices of its two ends, the true distance, and the error of the mapper's and the
//! GMapping-corrected poses. Shows whether the error sits on consecutive scans or loop pairs.
//!
//! `cargo run --release -p slam --example diag_relations -- [SEED] [CONFIG]`
use std::path::PathBuf;

use slam::metrics::read_relations;
use slam::{INTEL_GFS_TO_UNIX, Mapper2d, MapperConfig, Trajectory};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let data = root.join("../shared/data/real/carmen");
    let config = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or(root.join("configs/slam/carmen.json"));
    let cfg = MapperConfig::load(&config)?;
    let noise = common::with_seed(cfg.odometry_noise, args.get(1))?;
    let (scans, truth) = common::noisy_log(&data.join("intel.gfs.log"), &noise)?;
    let mut mapper = Mapper2d::new(cfg);
    let node_truth: Vec<_> = common::insert_all(&mut mapper, &scans)
        .into_iter()
        .map(|i| truth[i])
        .collect();
    mapper.finish();
    let traj = mapper.trajectory();
    // Consecutive nodes: error of the final (global) increment against the corrected one.
    let nodes = mapper.nodes();
    let mut inc: Vec<(f64, f64, usize)> = (1..nodes.len())
        .map(|k| {
            let est = nodes[k - 1].global.inverse().compose(&nodes[k].global);
            let tru = node_truth[k - 1].inverse().compose(&node_truth[k]);
            let e = est.compose(&tru.inverse());
            (e.x.hypot(e.y), e.yaw.abs().to_degrees(), k)
        })
        .collect();
    inc.sort_by(|a, b| b.0.total_cmp(&a.0));
    let q = |f: f64| inc[((inc.len() - 1) as f64 * (1.0 - f)) as usize].0;
    println!(
        "consecutive increments vs corrected: median {:.4} m, p90 {:.4}, p99 {:.4}, max {:.4}",
        q(0.5),
        q(0.9),
        q(0.99),
        inc[0].0
    );
    for (t, r, k) in inc.iter().take(8) {
        println!("  node {k}: {t:.3} m {r:.2}°");
    }
    inc.sort_by(|a, b| b.1.total_cmp(&a.1));
    for (t, r, k) in inc.iter().take(5) {
        println!("  node {k}: {t:.3} m {r:.2}° (by rotation)");
    }
    let gfs = Trajectory::new(
        scans
            .iter()
            .zip(&truth)
            .map(|(s, p)| (s.timestamp, *p))
            .collect(),
    );
    let rels = read_relations(&data.join("intel.relations"))?;
    println!("i j gap dist_m err_m err_deg gfs_err_m gfs_err_deg");
    for rel in &rels {
        let (Some((i, p1)), Some((j, p2))) = (
            traj.at(rel.t1 - INTEL_GFS_TO_UNIX, 0.006),
            traj.at(rel.t2 - INTEL_GFS_TO_UNIX, 0.006),
        ) else {
            continue;
        };
        let (Some((_, g1)), Some((_, g2))) = (
            gfs.at(rel.t1 - INTEL_GFS_TO_UNIX, 0.006),
            gfs.at(rel.t2 - INTEL_GFS_TO_UNIX, 0.006),
        ) else {
            continue;
        };
        let e = p1.inverse().compose(&p2).compose(&rel.relative.inverse());
        let g = g1.inverse().compose(&g2).compose(&rel.relative.inverse());
        println!(
            "{i} {j} {} {:.3} {:.4} {:.3} {:.4} {:.3}",
            j as i64 - i as i64,
            rel.relative.x.hypot(rel.relative.y),
            e.x.hypot(e.y),
            e.yaw.abs().to_degrees(),
            g.x.hypot(g.y),
            g.yaw.abs().to_degrees()
        );
    }
    Ok(())
}
