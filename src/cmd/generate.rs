//! `ganslam generate`: the paired erroneous/clean dataset for the GAN (see the README).
use std::path::PathBuf;
use std::time::Instant;

use agent::generate::{GenerateConfig, RunOptions, pairs_sheet, read_manifest, select_plans};
use anyhow::Context;
use houseexpo::Split;

use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    /// HouseExpo plans: a json.tar.gz, a folder of *.json, or one plan.
    #[arg(long)]
    plans: PathBuf,
    /// Which plans: train, test or all (all: train/test by the official split lists found next
    /// to the plans, else by a hash of the id).
    #[arg(long, default_value = "all")]
    split: Split,
    /// Generator config (agents, augmentation, simulator config).
    #[arg(long, default_value = "configs/generate/gan-slam.json")]
    config: PathBuf,
    /// Dataset folder (created; an existing `generate` one is resumed).
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Use only the first K plans of the split.
    #[arg(long)]
    limit: Option<usize>,
    /// Also write a picture of the first N pairs (erroneous | paired clean) to this PNG.
    #[arg(long)]
    sheet: Option<PathBuf>,
    /// Pairs shown by --sheet.
    #[arg(long, default_value_t = 6)]
    sheet_pairs: usize,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let resolved = GenerateConfig::load(&args.config)
        .with_context(|| format!("loading config {}", args.config.display()))?;
    let t0 = Instant::now();
    let (jobs, failures) = select_plans(
        &args.plans,
        args.split,
        args.limit,
        resolved.config.test_fraction,
    )?;
    if jobs.is_empty() {
        anyhow::bail!(
            "{}: no plans in split {:?}{}",
            args.plans.display(),
            args.split,
            crate::cmd::train_agent::unreadable_note(&failures)
        );
    }
    let _out = crate::cmd::claim_out(&args.out, "generate", args.force)?;
    let n_agents = resolved.config.agents.len();
    eprintln!(
        "{} plans × {} agents = {} samples → {} ({} plans unreadable)",
        jobs.len(),
        n_agents,
        jobs.len() * n_agents,
        args.out.display(),
        failures.len()
    );
    let pb = progress::bar((jobs.len() * n_agents) as u64, "pairs");
    pb.set_message("generate");
    let opts = RunOptions {
        out: args.out.clone(),
        workers: args.workers,
    };
    let t1 = Instant::now();
    let summary = agent::generate(&resolved, &jobs, failures, &opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    let secs = t1.elapsed().as_secs_f64();
    eprintln!(
        "{} pairs in the dataset ({} train, {} test): {} made in {:.1} s ({:.2} pairs/s), {} already there; plans loaded in {:.1} s",
        summary.pairs,
        summary.train_pairs,
        summary.test_pairs,
        summary.made,
        secs,
        summary.made as f64 / secs.max(1e-9),
        summary.skipped,
        (t1 - t0).as_secs_f64()
    );
    for (policy, s) in &summary.per_policy {
        eprintln!(
            "  {policy}: {} pairs, mean coverage {:.3}, mean steps {:.0}",
            s.pairs, s.mean_coverage, s.mean_steps
        );
    }
    if !summary.failures.is_empty() {
        eprintln!(
            "{} failures (listed in summary.json), first ones:",
            summary.failures.len()
        );
        for f in summary.failures.iter().take(5) {
            eprintln!("  {} agent {:?}: {}", f.plan, f.agent, f.error);
        }
    }
    if let Some(sheet) = &args.sheet {
        let done = read_manifest(&args.out)?;
        let picked: Vec<_> = done
            .values()
            .map(|l| &l.record)
            .take(args.sheet_pairs)
            .collect();
        let png = pairs_sheet(&args.out, &picked, resolved.config.augment.size)?;
        ogm::io::write_atomic(sheet, &png)
            .with_context(|| format!("writing {}", sheet.display()))?;
        eprintln!("wrote {} ({} pairs)", sheet.display(), picked.len());
    }
    Ok(())
}
