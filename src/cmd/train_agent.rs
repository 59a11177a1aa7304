//! `ganslam train-agent`: PPO training of the learned exploration agent on train-split plans.
use std::path::PathBuf;

use agent::generate::select_plans;
use agent::learned::{PpoConfig, PpoTrainer, UpdateLog};
use anyhow::Context;
use houseexpo::Split;

#[derive(clap::Args)]
pub struct Args {
    /// HouseExpo plans: a json.tar.gz, a folder of *.json, or one plan.
    #[arg(long)]
    plans: PathBuf,
    /// Which plans to train on (official split lists next to the plans, else a hash of the id).
    #[arg(long, default_value = "train")]
    split: Split,
    /// Use only the first K plans of the split.
    #[arg(long)]
    limit: Option<usize>,
    /// PPO config (configs/agent/ppo.json).
    #[arg(long, default_value = "configs/agent/ppo.json")]
    config: PathBuf,
    /// Agent folder: policy.bpk + policy.json, train.jsonl, checkpoint/.
    #[arg(long)]
    out: PathBuf,
    /// Continue from OUT/checkpoint (same weights, Adam state and episode draws).
    #[arg(long)]
    resume: bool,
    /// Override the config's total environment steps.
    #[arg(long)]
    total_steps: Option<u64>,
    /// Start over in an OUT that holds a run (its log is emptied and its checkpoint replaced),
    /// or write into a folder that is not a `train-agent` run.
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let (plans, unreadable) = load_plans(&args.plans, args.split, args.limit)?;
    eprintln!("{} training plans ({unreadable} unreadable)", plans.len());
    let _out = crate::cmd::claim_out(&args.out, "train-agent", args.force)?;
    let dev = agent::learned::train_device();
    let log = args.out.join("train.jsonl");
    let mut trainer = if args.resume {
        let t = PpoTrainer::resume(&args.out, args.total_steps, plans, dev)?;
        truncate_log(&log, t.updates)?;
        eprintln!(
            "resuming {} at update {} ({} steps)",
            args.out.display(),
            t.updates,
            t.steps
        );
        t
    } else {
        let mut cfg = PpoConfig::load(&args.config)?;
        if let Some(t) = args.total_steps {
            cfg.total_steps = t;
        }
        let sim_path = cfg.sim_path(&args.config);
        let sim_cfg = sim::SimConfig::load(&sim_path).with_context(|| {
            format!(
                "{}: key `sim` names {}",
                args.config.display(),
                sim_path.display()
            )
        })?;
        let saved = args.out.join("checkpoint").join("state.json");
        anyhow::ensure!(
            args.force || !saved.is_file(),
            "{}: already holds a training run (checkpoint {}); pass --resume to continue it, --force to start it over, or choose another --out",
            args.out.display(),
            saved.display()
        );
        if log.exists() {
            std::fs::remove_file(&log).with_context(|| format!("removing {}", log.display()))?;
        }
        PpoTrainer::new(cfg, sim_cfg, plans, dev)?
    };
    let total = trainer.cfg.total_updates();
    let per = trainer.cfg.samples_per_update();
    let pb = crate::progress::bar(total * per, "steps");
    pb.set_position(trainer.steps);
    let mut last: Option<UpdateLog> = None;
    while !trainer.done() {
        let l = trainer.update()?;
        append_jsonl(&log, &l)?;
        pb.set_position(l.steps);
        pb.set_message(format!(
            "{:.0} steps/s · return {:.2} · coverage {:.3} · entropy {:.2}",
            l.steps_per_s, l.mean_return, l.mean_coverage, l.loss.entropy
        ));
        if l.update % trainer.cfg.checkpoint_every == 0 {
            trainer.save_checkpoint(&args.out)?;
        }
        last = Some(l);
    }
    pb.finish();
    trainer.save_checkpoint(&args.out)?;
    let skipped = trainer.failures();
    if !skipped.is_empty() {
        eprintln!(
            "{} plan draws could not be simulated and were skipped (first: {} — {})",
            skipped.len(),
            skipped[0].0,
            skipped[0].1
        );
    }
    if let Some(l) = last {
        eprintln!(
            "done: {} updates, {} steps; last update {:.0} steps/s, mean return {:.3}, mean episode coverage {:.3}",
            l.update, l.steps, l.steps_per_s, l.mean_return, l.mean_coverage
        );
    }
    eprintln!("policy: {}", args.out.join("policy.bpk").display());
    Ok(())
}

/// The plans of `split` (at most `limit`), and how many could not be read; an error when none.
pub(crate) fn load_plans(
    path: &std::path::Path,
    split: Split,
    limit: Option<usize>,
) -> anyhow::Result<(Vec<houseexpo::Plan>, usize)> {
    let (jobs, unreadable) = select_plans(path, split, limit, 0.1)?;
    let plans: Vec<houseexpo::Plan> = jobs.into_iter().map(|j| j.plan).collect();
    anyhow::ensure!(
        !plans.is_empty(),
        "{}: no {split:?} plans{}",
        path.display(),
        unreadable_note(&unreadable)
    );
    Ok((plans, unreadable.len()))
}

/// When no plan could be used, why the unreadable ones were refused (the first one's error).
pub(crate) fn unreadable_note(failures: &[agent::generate::Failure]) -> String {
    match failures.first() {
        None => String::new(),
        Some(f) => format!(
            " ({} unreadable; the first, {}: {})",
            failures.len(),
            f.plan,
            f.error
        ),
    }
}

fn append_jsonl(path: &std::path::Path, v: &UpdateLog) -> anyhow::Result<()> {
    ogm::io::append_jsonl(path, v).with_context(|| format!("writing {}", path.display()))
}

/// Keep the log lines of updates `<= updates` (after a resume).
fn truncate_log(path: &std::path::Path, updates: u64) -> anyhow::Result<()> {
    ogm::io::truncate_jsonl(path, "update", updates)
        .with_context(|| format!("rewriting {}", path.display()))
}
