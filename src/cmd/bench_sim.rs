//! `ganslam bench --what sim`: simulator speed per preset on a folder of plans, 1 and 2 threads,
//! next to the original PseudoSLAM's figures measured on the same kind of machine
//! (../shared/reference/pseudoslam_bench.md). Human table on stderr, JSON on stdout.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use houseexpo::{Plan, PlanSource};
use rayon::prelude::*;
use sim::bench::{SCAN_POSES, STEPS, Totals, bench_plan, original};
use sim::{SimConfig, Simulator, World};

use crate::progress;

pub fn run(input: &Path, limit: Option<usize>) -> anyhow::Result<()> {
    let source = PlanSource::open(input)
        .with_context(|| format!("bench sim: plans from {}", input.display()))?;
    let mut plans: Vec<Plan> = Vec::new();
    for item in source.iter().take(limit.unwrap_or(usize::MAX)) {
        plans.push(item?.1);
    }
    eprintln!(
        "bench sim: {} plans from {}, {STEPS} random actions and {SCAN_POSES} scan poses per plan",
        plans.len(),
        input.display()
    );
    let mut rows = Vec::new();
    for preset in ["pseudoslam-gym", "pseudoslam-demo", "gan-slam"] {
        let path = PathBuf::from("configs/sim").join(format!("{preset}.json"));
        let cfg = SimConfig::load(&path)?;
        // 1 thread: plans in sequence.
        let pb = progress::bar(plans.len() as u64, "plans");
        pb.set_message(format!("{preset}, 1 thread"));
        let mut one = Totals::default();
        let t = Instant::now();
        for (i, plan) in plans.iter().enumerate() {
            one = one.merge(bench_plan(plan, &cfg, i as u64)?);
            pb.inc(1);
        }
        let one_wall = t.elapsed().as_secs_f64();
        pb.finish_and_clear();
        // 2 threads: plans in parallel; throughput = work / wall time.
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build()?;
        let t = Instant::now();
        let two: anyhow::Result<Vec<Totals>> = pool.install(|| {
            plans
                .par_iter()
                .enumerate()
                .map(|(i, p)| bench_plan(p, &cfg, i as u64).map_err(anyhow::Error::from))
                .collect()
        });
        let two_wall = t.elapsed().as_secs_f64();
        let two = two?.into_iter().fold(Totals::default(), Totals::merge);
        let scale = one_wall / two_wall;
        let scans_s = one.scans as f64 / one.scan_s;
        let cast_s = one.scans as f64 / one.cast_s;
        let steps_s = one.steps as f64 / one.step_s;
        let row = serde_json::json!({
            "preset": preset,
            "plans": plans.len(),
            "beams": Simulator::new(World::from_plan(&plans[0], &cfg, 0)?, &cfg, 0)?.n_beams(),
            "scans_per_s_1t": scans_s,
            "casts_per_s_1t": cast_s,
            "ms_per_scan_1t": 1e3 / scans_s,
            "steps_per_s_1t": steps_s,
            "scans_per_step": one.step_scans as f64 / one.steps as f64,
            "s_per_episode_1t": one.episode_s / one.episodes as f64,
            "steps_per_s_2t": steps_s * scale,
            "scans_per_s_2t": scans_s * scale,
            "two_thread_speedup": scale,
            "wall_s_1t": one_wall,
            "wall_s_2t": two_wall,
            "original_steps_per_s_1t": original(preset).map(|o| o.0),
            "original_ms_per_scan_1t": original(preset).map(|o| o.1),
            "original_steps_per_s_2p": original(preset).map(|o| o.2),
            "speedup_steps_1t": original(preset).map(|o| steps_s / o.0),
            "speedup_scans_1t": original(preset).map(|o| scans_s * o.1 / 1e3),
        });
        let _ = two;
        rows.push(row);
    }
    eprintln!(
        "{:<16} {:>6} {:>11} {:>9} {:>11} {:>11} {:>9} {:>11} {:>13} {:>13} {:>9} {:>9}",
        "preset",
        "beams",
        "scans/s 1t",
        "ms/scan",
        "steps/s 1t",
        "steps/s 2t",
        "scans/st",
        "s/episode",
        "orig steps/s",
        "orig ms/scan",
        "×steps",
        "×scans"
    );
    for r in &rows {
        let f = |k: &str| r[k].as_f64().map_or("–".to_string(), |v| format!("{v:.3}"));
        let g = |k: &str| r[k].as_f64().map_or("–".to_string(), |v| format!("{v:.0}"));
        eprintln!(
            "{:<16} {:>6} {:>11} {:>9} {:>11} {:>11} {:>9} {:>11} {:>13} {:>13} {:>9} {:>9}",
            r["preset"].as_str().unwrap_or(""),
            r["beams"],
            g("scans_per_s_1t"),
            f("ms_per_scan_1t"),
            g("steps_per_s_1t"),
            g("steps_per_s_2t"),
            f("scans_per_step"),
            f("s_per_episode_1t"),
            g("original_steps_per_s_1t"),
            f("original_ms_per_scan_1t"),
            g("speedup_steps_1t"),
            g("speedup_scans_1t"),
        );
    }
    println!(
        "{}",
        serde_json::json!({ "bench": "sim", "input": input.display().to_string(), "rows": rows })
    );
    Ok(())
}
