//! Simulator benchmark without the CLI (a quick release build of this crate only):
//! `cargo run --release -p sim --example bench_sim [PLAN_DIR [PRESET...]]` from the repository
//! root (default: all three presets).
//! Same measurements as `ganslam bench --what sim`.
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use houseexpo::{Plan, PlanSource};
use sim::SimConfig;
use sim::bench::{Totals, bench_plan, original};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "../shared/data/houseexpo/json".into());
    let plans: Vec<Plan> = PlanSource::open(&dir)?
        .iter()
        .map(|r| r.map(|p| p.1))
        .collect::<Result<_, _>>()?;
    println!("{} plans from {dir}", plans.len());
    println!(
        "{:<16} {:>10} {:>8} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9}",
        "preset",
        "scans/s",
        "ms/scan",
        "casts/s",
        "steps/s",
        "steps/s2t",
        "scans/st",
        "s/episode",
        "×orig st"
    );
    let mut presets: Vec<String> = std::env::args().skip(2).collect();
    if presets.is_empty() {
        presets = ["pseudoslam-gym", "pseudoslam-demo", "gan-slam"]
            .map(String::from)
            .to_vec();
    }
    for preset in &presets {
        let cfg = SimConfig::load(std::path::Path::new(&format!("configs/sim/{preset}.json")))?;
        let t = Instant::now();
        let mut one = Totals::default();
        for (i, p) in plans.iter().enumerate() {
            one = one.merge(bench_plan(p, &cfg, i as u64)?);
        }
        let one_wall = t.elapsed().as_secs_f64();
        let next = AtomicUsize::new(0);
        let t = Instant::now();
        std::thread::scope(|s| {
            for _ in 0..2 {
                s.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(p) = plans.get(i) else { break };
                        let _ = bench_plan(p, &cfg, i as u64);
                    }
                });
            }
        });
        let scale = one_wall / t.elapsed().as_secs_f64();
        let steps = one.steps as f64 / one.step_s;
        let scans = one.scans as f64 / one.scan_s;
        println!(
            "{:<16} {:>10.0} {:>8.4} {:>10.0} {:>10.0} {:>10.0} {:>9.2} {:>9.4} {:>9}",
            preset,
            scans,
            1e3 / scans,
            one.scans as f64 / one.cast_s,
            steps,
            steps * scale,
            one.step_scans as f64 / one.steps as f64,
            one.episode_s / one.episodes as f64,
            original(preset).map_or("–".into(), |o| format!("{:.0}", steps / o.0)),
        );
    }
    Ok(())
}
