//! `ganslam eval-agent`: mean coverage ± std of exploration policies on held-out plans.
use std::path::PathBuf;

use agent::eval::eval_policies;
use anyhow::Context;
use houseexpo::Split;

#[derive(clap::Args)]
pub struct Args {
    /// HouseExpo plans: a json.tar.gz, a folder of *.json, or one plan.
    #[arg(long)]
    plans: PathBuf,
    #[arg(long, default_value = "test")]
    split: Split,
    /// Use only the first K plans of the split.
    #[arg(long)]
    limit: Option<usize>,
    /// Comma-separated: random, uniform, frontier, learned:PATH (policy.bpk or its folder).
    #[arg(long, default_value = "random,frontier")]
    policies: String,
    /// Step budget of every episode.
    #[arg(long, default_value_t = 200)]
    steps: usize,
    /// Simulator config (default: the first learned policy's training config, else
    /// configs/sim/gan-slam.json).
    #[arg(long)]
    sim: Option<PathBuf>,
    /// Error severity (multiplies every error model of the simulator config).
    #[arg(long, default_value_t = 1.0)]
    severity: f64,
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// Also write the per-episode coverages as JSON.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let policies: Vec<String> = args
        .policies
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    anyhow::ensure!(!policies.is_empty(), "--policies: no policy named");
    let sim_cfg = match &args.sim {
        Some(p) => sim::SimConfig::load(p)?,
        None => match policies.iter().find_map(|p| p.strip_prefix("learned:")) {
            Some(path) => agent::learned::policy::load_meta(std::path::Path::new(path))?.sim,
            None => sim::SimConfig::load(std::path::Path::new("configs/sim/gan-slam.json"))?,
        },
    };
    let (plans, unreadable) = super::train_agent::load_plans(&args.plans, args.split, args.limit)?;
    let pb = crate::progress::bar(plans.len() as u64, "plans");
    let (scores, failures) = eval_policies(
        &plans,
        &sim_cfg,
        &policies,
        args.steps,
        args.severity,
        args.seed,
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    println!(
        "{} plans ({:?} split), {} steps, severity {}, simulator \"{}\"",
        plans.len() - failures.len(),
        args.split,
        args.steps,
        args.severity,
        sim_cfg.name
    );
    println!("| policy | episodes | coverage mean ± std | episodes with a crash |");
    println!("|---|---|---|---|");
    for s in &scores {
        println!(
            "| {} | {} | {:.3} ± {:.3} | {} |",
            s.policy, s.episodes, s.mean, s.std, s.crashed
        );
    }
    if !failures.is_empty() || unreadable > 0 {
        eprintln!(
            "{} plans could not be simulated, {} unreadable (first: {:?})",
            failures.len(),
            unreadable,
            failures.first()
        );
    }
    if let Some(out) = &args.out {
        let json = serde_json::to_vec_pretty(&scores)?;
        ogm::io::write_atomic(out, &json).with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}
