//! Intel benchmark: map `intel.gfs.log` from seeded noisy odometry and score it on the
//! Kümmerle relations; prints accuracy and speed next to the published numbers.
//!
//! `cargo run --release -p slam --example bench_intel -- [CONFIG] [DATA_DIR] [SEED]`
use std::path::PathBuf;
use std::time::Instant;

use slam::metrics::{RelationsReport, read_relations, relation_errors, relations_error};
use slam::{INTEL_GFS_TO_UNIX, Mapper2d, MapperConfig, Trajectory};

mod common;

/// On-CPU time of the calling thread (s) from `/proc/thread-self/schedstat`: wall time on the
/// shared 2-core box counts other sessions' load. `None` off Linux.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// On-CPU time of the whole process (s, all threads: the loop-closure search runs on rayon's
/// pool) from `/proc/self/stat` utime + stime, in clock ticks of 10 ms.
fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = s.get(s.rfind(')')? + 2..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = args
        .get(1)
        .map(PathBuf::from)
        .unwrap_or(root.join("configs/slam/carmen.json"));
    let data = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or(root.join("../shared/data/real/carmen"));
    let cfg = MapperConfig::load(&config)?;
    let noise = common::with_seed(cfg.odometry_noise, args.get(3))?;
    let (scans, truth) = common::noisy_log(&data.join("intel.gfs.log"), &noise)?;
    let rels = read_relations(&data.join("intel.relations"))?;
    let duration = scans.last().map(|s| s.timestamp).unwrap_or(0.0) - scans[0].timestamp;
    let t0 = Instant::now();
    let c0 = thread_cpu_seconds();
    let p0 = process_cpu_seconds();
    let final_iterations = cfg.final_optimization_iterations;
    let mut mapper = Mapper2d::new(cfg);
    common::insert_all(&mut mapper, &scans);
    // What `finish` does, in two timed steps: the final optimisation, the global refinement.
    mapper.optimize(final_iterations);
    let c1 = thread_cpu_seconds();
    mapper.refine_globally();
    let stats = mapper.stats();
    let secs = t0.elapsed().as_secs_f64();
    let c2 = thread_cpu_seconds();
    let process_cpu = p0.zip(process_cpu_seconds()).map(|(a, b)| b - a);
    let cpu = c0.zip(c2).map(|(a, b)| b - a);
    let refine_cpu = c1.zip(c2).map(|(a, b)| b - a);
    let traj = mapper.trajectory();
    let r = relations_error(&rels, &traj, INTEL_GFS_TO_UNIX, 0.006)?;
    let odom = Trajectory::new(scans.iter().map(|s| (s.timestamp, s.odom)).collect());
    let o = relations_error(&rels, &odom, INTEL_GFS_TO_UNIX, 0.006)?;
    let gfs = Trajectory::new(
        scans
            .iter()
            .zip(&truth)
            .map(|(s, p)| (s.timestamp, *p))
            .collect(),
    );
    let g = relations_error(&rels, &gfs, INTEL_GFS_TO_UNIX, 0.006)?;
    // Relations whose two stamps resolve to the same scan score the identity whatever the
    // estimate; this score leaves them out.
    let distinct = |t: &Trajectory| {
        let e: Vec<_> = relation_errors(&rels, t, INTEL_GFS_TO_UNIX, 0.006)
            .into_iter()
            .filter(|e| e.i != e.j)
            .collect();
        RelationsReport::from_errors(&e, rels.len())
    };
    let (rd, gd) = (distinct(&traj), distinct(&gfs));
    eprintln!("{stats:?}");
    println!(
        "| Intel, {} of {} relations (seed {}) | abs trans (m) | abs rot (°) |",
        r.matched, r.total, noise.seed
    );
    println!("|---|---|---|");
    println!(
        "| noisy odometry (input) | {:.4} | {:.3} |",
        o.abs_trans, o.abs_rot_deg
    );
    println!(
        "| ganslam mapper | {:.4} | {:.3} |",
        r.abs_trans, r.abs_rot_deg
    );
    println!(
        "| GMapping-corrected log poses | {:.4} | {:.3} |",
        g.abs_trans, g.abs_rot_deg
    );
    println!(
        "| ganslam mapper, {} relations with two distinct scans | {:.4} | {:.3} |",
        rd.matched, rd.abs_trans, rd.abs_rot_deg
    );
    println!(
        "| GMapping-corrected log poses, same {} | {:.4} | {:.3} |",
        gd.matched, gd.abs_trans, gd.abs_rot_deg
    );
    println!("| Graph Mapping (Kümmerle 2009) | 0.031 ± 0.026 | 1.3 ± 4.7 |");
    println!("| Cartographer (Hess 2016) | 0.0229 ± 0.0239 | 0.453 ± 1.335 |");
    println!(
        "| speed | {secs:.2} s wall for {duration:.0} s of log = {:.0}× real time (1 thread) | Cartographer 15× |",
        duration / secs
    );
    if let (Some(cpu), Some(r)) = (cpu, refine_cpu) {
        println!(
            "| speed, main-thread CPU time | {cpu:.2} s = {:.0}× real time (global refinement {r:.2} s) | |",
            duration / cpu
        );
    }
    if let Some(p) = process_cpu {
        println!(
            "| speed, process CPU time (all {} threads) | {p:.2} s = {:.0}× real time per core-second | |",
            rayon::current_num_threads(),
            duration / p
        );
    }
    Ok(())
}
