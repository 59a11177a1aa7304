//! Coverage after 100/200/500 steps, random vs frontier, on every plan of a folder:
//! `cargo run -p agent --release --example coverage -- configs/sim/gan-slam.json ../shared/data/houseexpo/json`
use std::time::Instant;

use agent::{AgentSpec, FrontierParams, run_episode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let cfg = sim::SimConfig::load(std::path::Path::new(&args[1]))?;
    let source = houseexpo::PlanSource::open(&args[2])?;
    let budgets = [100usize, 200, 500];
    let mut sums = [[0.0f64; 3]; 2];
    let mut secs = [0.0f64; 2];
    let mut n = 0usize;
    for item in source.iter() {
        let (_, plan) = item?;
        let world = sim::World::from_plan(&plan, &cfg, 1)?;
        for (p, policy) in ["random", "frontier"].iter().enumerate() {
            for (b, &steps) in budgets.iter().enumerate() {
                let spec = AgentSpec {
                    policy: policy.to_string(),
                    steps,
                    severity: 1.0,
                };
                let t = Instant::now();
                let ep = run_episode(&world, &cfg, &spec, &FrontierParams::default(), 7)?;
                secs[p] += t.elapsed().as_secs_f64();
                sums[p][b] += ep.coverage;
            }
        }
        n += 1;
    }
    for (p, policy) in ["random", "frontier"].iter().enumerate() {
        println!(
            "{policy}: plans {n} coverage@100 {:.3} @200 {:.3} @500 {:.3} ({:.1} s for {} episodes)",
            sums[p][0] / n as f64,
            sums[p][1] / n as f64,
            sums[p][2] / n as f64,
            secs[p],
            3 * n
        );
    }
    Ok(())
}
