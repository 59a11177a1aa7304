//! Coverage and time of one policy on plans: `cargo run -p agent --release --example explore -- SIMCFG POLICY STEPS SEVERITY PLAN.json...`
use std::time::Instant;

use agent::{AgentSpec, FrontierParams, run_episode};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let cfg = sim::SimConfig::load(std::path::Path::new(&args[1]))?;
    let spec = AgentSpec {
        policy: args[2].clone(),
        steps: args[3].parse()?,
        severity: args[4].parse()?,
    };
    for p in &args[5..] {
        let plan = houseexpo::Plan::load(p)?;
        let t = Instant::now();
        let world = sim::World::from_plan(&plan, &cfg, 1)?;
        let tw = t.elapsed().as_secs_f64();
        let ep = run_episode(&world, &cfg, &spec, &FrontierParams::default(), 7)?;
        println!(
            "{} {}x{} world {:.3}s total {:.3}s steps {} cov {:.3} finished {} crashed {}",
            plan.id,
            world.meta().width,
            world.meta().height,
            tw,
            t.elapsed().as_secs_f64(),
            ep.steps,
            ep.coverage,
            ep.finished,
            ep.crashed
        );
    }
    Ok(())
}
