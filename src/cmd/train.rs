//! `ganslam train`: CUT/QS-Attn training on a `generate`-style dataset folder.
use std::path::PathBuf;

use anyhow::Context;
use gan::train::{append_jsonl, run_paths, truncate_log};
use gan::{GanConfig, Trainer, data::Dataset};

#[derive(clap::Args)]
pub struct Args {
    /// Dataset folder with trainA/, trainB/ (and optional testA/, testB/, pairedB/).
    #[arg(long)]
    data: PathBuf,
    /// Preset JSON (configs/gan/cpu-small.json, configs/gan/paper-256.json).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run folder: losses.jsonl, eval.jsonl, samples/, checkpoint/, generator.bpk.
    #[arg(long)]
    out: PathBuf,
    /// Continue from OUT/checkpoint (same optimizer state, same data order).
    #[arg(long)]
    resume: bool,
    /// Override the preset's iteration cap (0 = the preset's epochs).
    #[arg(long)]
    max_iters: Option<u64>,
    /// Override the preset's supervised warm-up (`supervised_iters`), e.g. to see CUT's
    /// losses within a short run.
    #[arg(long)]
    supervised_iters: Option<u64>,
    /// Start over in an OUT that holds a run (its logs are emptied and its checkpoint replaced),
    /// or write into a folder that is not a `train` run.
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = match &args.config {
        Some(p) => Some(GanConfig::load(p)?),
        None => None,
    };
    let dev = gan::default_device().autodiff();
    let _out = crate::cmd::claim_out(&args.out, "train", args.force)?;
    let mut trainer = if args.resume {
        let size = match &cfg {
            Some(c) => c.model.size,
            None => {
                let p = args.out.join("checkpoint").join("config.json");
                GanConfig::load(&p)?.model.size
            }
        };
        let data = Dataset::open(&args.data, size)?;
        let mut cfg = cfg;
        if let (Some(c), Some(m)) = (cfg.as_mut(), args.max_iters) {
            c.max_iters = m;
        }
        let mut t = Trainer::resume(&args.out, cfg, data, dev)?;
        if let Some(m) = args.max_iters {
            t.cfg.max_iters = m;
        }
        let (losses, evals, _) = run_paths(&args.out);
        truncate_log(&losses, t.iter)?;
        truncate_log(&evals, t.iter)?;
        eprintln!("resuming {} at iteration {}", args.out.display(), t.iter);
        t
    } else {
        let mut cfg = cfg.context("--config is required unless --resume")?;
        refuse_restart(&args, &cfg)?;
        if let Some(m) = args.max_iters {
            cfg.max_iters = m;
        }
        if let Some(w) = args.supervised_iters {
            cfg.supervised_iters = w;
        }
        let data = Dataset::open(&args.data, cfg.model.size)?;
        Trainer::new(cfg, data, dev)?
    };
    let (losses, evals, samples) = run_paths(&args.out);
    let total = trainer.total_iters();
    let pb = crate::progress::bar(total, "it");
    pb.set_position(trainer.iter);
    let mut last = None;
    while trainer.iter < total {
        let l = trainer.step();
        if !l.all_finite() {
            pb.abandon();
            return Err(non_finite(&args, &l));
        }
        let c = &trainer.cfg;
        if l.iter % c.log_every.max(1) == 0 || l.iter == total {
            append_jsonl(&losses, &l)?;
        }
        pb.set_message(format!(
            "D {:.3} G {:.3} NCE {:.3}/{:.3}",
            l.d, l.g_gan, l.nce_x, l.nce_y
        ));
        pb.inc(1);
        if c.sample_every > 0 && l.iter % c.sample_every == 0 {
            let png = trainer.sample_grid()?;
            gan::write_atomic(&samples.join(format!("iter_{:07}.png", l.iter)), &png)?;
        }
        if c.eval_every > 0 && l.iter % c.eval_every == 0 {
            append_jsonl(&evals, &trainer.evaluate())?;
        }
        if c.checkpoint_every > 0 && l.iter % c.checkpoint_every == 0 {
            trainer.save_checkpoint(&args.out)?;
        }
        last = Some(l);
    }
    pb.finish();
    trainer.save_checkpoint(&args.out)?;
    let png = trainer.sample_grid()?;
    gan::write_atomic(&samples.join(format!("iter_{:07}.png", trainer.iter)), &png)?;
    let ev = trainer.evaluate();
    append_jsonl(&evals, &ev)?;
    write_loss_curve(&losses, &args.out.join("losses.png"))?;
    if let Some(l) = last {
        eprintln!(
            "done: {} iterations; last D {:.4} G_GAN {:.4} NCE_X {:.4} NCE_Y {:.4}",
            trainer.iter, l.d, l.g_gan, l.nce_x, l.nce_y
        );
    }
    if ev.maps > 0 {
        let (i, o) = (&ev.input.card, &ev.output.card);
        eprintln!(
            "held-out ({} maps against pairedB, input → output): wall F1 @2 {:.3} → {:.3}, \
             false walls {:.3} → {:.3}, leak {:.3} → {:.3}, free recall (hull) {:.3} → {:.3}, \
             wall IoU {:.3} → {:.3}",
            ev.maps,
            i.wall_f1_2,
            o.wall_f1_2,
            i.false_walls,
            o.false_walls,
            i.leak,
            o.leak,
            i.free_recall_hull,
            o.free_recall_hull,
            ev.input.wall_iou,
            ev.output.wall_iou
        );
    }
    eprintln!("generator: {}", args.out.join("generator.bpk").display());
    Ok(())
}

/// `losses.png` from the run's whole `losses.jsonl` ([`gan::curve::loss_curve_png`]).
fn write_loss_curve(log: &std::path::Path, png: &std::path::Path) -> anyhow::Result<()> {
    let text =
        std::fs::read_to_string(log).with_context(|| format!("reading {}", log.display()))?;
    let losses: Vec<gan::StepLosses> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{} line {}", log.display(), i + 1))
        })
        .collect::<anyhow::Result<_>>()?;
    let (bytes, _) = gan::curve::loss_curve_png(&losses)?;
    gan::write_atomic(png, &bytes)?;
    Ok(())
}

/// Without `--resume`, an OUT holding a run (a checkpoint) is only started over with `--force`:
/// its logs are emptied so the new run's lines are not mixed with the old ones.
fn refuse_restart(args: &Args, cfg: &GanConfig) -> anyhow::Result<()> {
    let saved = ["checkpoint", "checkpoint.old"]
        .iter()
        .map(|d| args.out.join(d).join("config.json"))
        .find(|p| p.is_file());
    let Some(saved) = saved else {
        return Ok(());
    };
    if !args.force {
        let same = GanConfig::load(&saved).is_ok_and(|s| s.model == cfg.model);
        anyhow::bail!(
            "{}: already holds a training run{} (checkpoint {}); pass --resume to continue it, --force to start it over, or choose another --out",
            args.out.display(),
            if same {
                ""
            } else {
                " with another network config"
            },
            saved.display()
        );
    }
    let (losses, evals, _) = run_paths(&args.out);
    truncate_log(&losses, 0)?;
    truncate_log(&evals, 0)?;
    Ok(())
}

/// A non-finite loss stops the run: the weights it updated are unusable, so nothing more is
/// written and the last checkpoint (if any) stays as it was.
fn non_finite(args: &Args, l: &gan::StepLosses) -> anyhow::Error {
    let kept = match std::fs::read_to_string(args.out.join("checkpoint").join("state.json")) {
        Ok(s) => format!(
            "the last good checkpoint ({}) is kept in {}",
            s.trim(),
            args.out.join("checkpoint").display()
        ),
        Err(_) => "no checkpoint had been written yet".to_string(),
    };
    anyhow::anyhow!(
        "iteration {}: a loss is not finite (D {}, G_GAN {}, NCE_X {}, NCE_Y {}, paired {}); training stopped (lower the learning rate or the init gain); {kept}",
        l.iter,
        l.d,
        l.g_gan,
        l.nce_x,
        l.nce_y,
        l.paired
    )
}
