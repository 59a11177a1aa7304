//! Try global-refinement settings on one Intel run: maps once (without the refinement), then
//! refines the optimised poses with each `global_refinement` JSON given and scores it.
//!
//! `cargo run --release -p slam --example tune_refine -- SEED PARAMS.json...`
use std::path::PathBuf;

use slam::bundle::{GlobalRefinement, refine_poses};
use slam::metrics::{RelationsReport, read_relations, relation_errors};
use slam::submap::voxel_filter;
use slam::{INTEL_GFS_TO_UNIX, Mapper2d, MapperConfig, Trajectory};

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let data = root.join("../shared/data/real/carmen");
    let mut cfg = MapperConfig::load(&root.join("configs/slam/carmen.json"))?;
    cfg.global_refinement.rounds = 0;
    let noise = common::with_seed(cfg.odometry_noise, args.get(1))?;
    let (scans, _) = common::noisy_log(&data.join("intel.gfs.log"), &noise)?;
    let voxel = cfg.voxel_filter_size;
    let mut mapper = Mapper2d::new(cfg);
    common::insert_all(&mut mapper, &scans);
    mapper.finish();
    let rels = read_relations(&data.join("intel.relations"))?;
    let score = |poses: &[ogm::Pose2]| {
        let t = Trajectory::new(
            mapper
                .nodes()
                .iter()
                .zip(poses)
                .map(|(n, p)| (n.timestamp, *p))
                .collect(),
        );
        let e = relation_errors(&rels, &t, INTEL_GFS_TO_UNIX, 0.006);
        let d: Vec<_> = e.iter().copied().filter(|e| e.i != e.j).collect();
        (
            RelationsReport::from_errors(&e, rels.len()),
            RelationsReport::from_errors(&d, rels.len()),
        )
    };
    let start: Vec<ogm::Pose2> = mapper.nodes().iter().map(|n| n.global).collect();
    let (a, d) = score(&start);
    println!(
        "no refinement: {:.4} m {:.3}° | distinct {:.4} m",
        a.abs_trans.mean, a.abs_rot_deg.mean, d.abs_trans.mean
    );
    let pts: Vec<Vec<(f64, f64)>> = mapper
        .nodes()
        .iter()
        .map(|n| voxel_filter(&n.points.hits, voxel))
        .collect();
    let refs: Vec<&[(f64, f64)]> = pts.iter().map(|p| p.as_slice()).collect();
    let odom: Vec<ogm::Pose2> = mapper.nodes().iter().map(|n| n.odom).collect();
    for f in &args[2..] {
        let p: GlobalRefinement = serde_json::from_str(&std::fs::read_to_string(f)?)?;
        let mut poses = start.clone();
        let t0 = std::time::Instant::now();
        let st = refine_poses(&refs, &mut poses, Some(&odom), &p);
        let (a, d) = score(&poses);
        println!(
            "{f}: {:.4} ± {:.4} m {:.3}° | distinct {:.4} ± {:.4} m {:.3}° | {:.2} s {st:?}",
            a.abs_trans.mean,
            a.abs_trans.std,
            a.abs_rot_deg.mean,
            d.abs_trans.mean,
            d.abs_trans.std,
            d.abs_rot_deg.mean,
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
