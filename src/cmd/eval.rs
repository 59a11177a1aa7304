//! `ganslam eval`: FID (or `fd_random_inception`) and pixel metrics of a generator, or of the
//! uncleaned inputs (`--baseline`), on a paired test set.
use std::path::PathBuf;

use anyhow::Context;

use gan::eval::{EvalOptions, FidInception, HashWeights, PthWeights, Subject, run_eval};

#[derive(clap::Args)]
pub struct Args {
    /// Generator weights (burnpack) with its `<stem>.json` beside it; not needed with --baseline.
    #[arg(long, required_unless_present = "baseline")]
    model: Option<PathBuf>,
    /// Dataset folder (`ganslam generate` layout: testA/, testB/, pairedB/, manifest.jsonl).
    #[arg(long)]
    data: PathBuf,
    /// Which split to score: test or train.
    #[arg(long, default_value = "test")]
    split: String,
    /// At most this many samples (a seeded subset when the split has more).
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Report folder: report.json, report.md, grid_random.png, grid_worst.png, outputs/.
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
    /// Score the inputs themselves (what the generator has to improve on).
    #[arg(long)]
    baseline: bool,
    /// pytorch-fid's Inception weights (pt_inception-2015-12-05-6726825d.pth) for real FID;
    /// without it the distance is `fd_random_inception` (a fixed-seed random Inception).
    #[arg(long)]
    inception: Option<PathBuf>,
    /// Skip the Inception distance (pixel metrics only; much faster).
    #[arg(long)]
    no_fid: bool,
    /// Seed of the sample subset, the reference subset and the random grid.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Wall boundary match tolerance in cells (Euclidean).
    #[arg(long, default_value_t = 1.0)]
    boundary_tolerance: f64,
    /// Samples per PNG grid.
    #[arg(long, default_value_t = 8)]
    grid: usize,
    #[command(flatten)]
    clean: super::clean::CleanFlags,
    /// Do not feed the dataset's time channels (`testA_time/`) to a time-channel model: it
    /// cleans the maps as if they had none (what the channel buys is the difference).
    #[arg(long)]
    no_time: bool,
    /// Also vectorise truth rasters, inputs and outputs and score them against the true
    /// polygons (pairedB_poly/) → OUT/vector_scores.{json,md}.
    #[arg(long)]
    vector: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let dev = gan::default_device();
    let inception = if args.no_fid {
        None
    } else {
        Some(match &args.inception {
            Some(p) => {
                let w = PthWeights::open(p)?;
                FidInception::load(&w, &dev)
                    .with_context(|| format!("loading Inception weights {}", p.display()))?
            }
            None => FidInception::load(&HashWeights::new(0), &dev)?,
        })
    };
    let cleaner = match (&args.model, args.baseline) {
        (Some(p), false) => Some(super::clean::load_cleaner(p, &dev)?),
        _ => None,
    };
    let subject = match &cleaner {
        Some(c) => Subject::Model {
            cleaner: c,
            options: args.clean.options(c),
            name: args
                .model
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            use_time: !args.no_time,
        },
        None => Subject::Baseline,
    };
    let opts = EvalOptions {
        data: args.data.clone(),
        split: args.split.clone(),
        n: args.n,
        seed: args.seed,
        boundary_tolerance_cells: args.boundary_tolerance,
        grid_samples: args.grid,
        batch: 8,
    };
    let _out = crate::cmd::claim_out(&args.out, "eval", args.force)?;
    let mut bars: Vec<(String, indicatif::ProgressBar)> = Vec::new();
    let mut progress = |stage: &str, done: usize, total: usize| {
        if bars.last().is_none_or(|(s, _)| s != stage) {
            if let Some((_, b)) = bars.last() {
                b.finish();
            }
            let b = crate::progress::bar(total as u64, "maps");
            b.set_message(stage.to_string());
            bars.push((stage.to_string(), b));
        }
        if let Some((_, b)) = bars.last() {
            b.set_position(done as u64);
        }
    };
    let report = run_eval(
        &opts,
        &subject,
        inception.as_ref(),
        &args.out,
        &mut progress,
    )?;
    if let Some((_, b)) = bars.last() {
        b.finish();
    }
    let o = &report.overall;
    println!(
        "{} samples: occupied IoU {:.3} -> {:.3}, free IoU {:.3} -> {:.3}, wall F1 {:.3} -> {:.3}",
        report.n,
        o.input.occupied_iou,
        o.output.occupied_iou,
        o.input.free_iou,
        o.output.free_iou,
        o.input.boundary_f1,
        o.output.boundary_f1
    );
    if let Some(d) = &report.distribution {
        println!(
            "{}: input {:.3}, output {:.3} (vs {} {})",
            d.metric, d.input, d.output, d.n_reference, d.reference
        );
    }
    println!("report: {}", args.out.join("report.md").display());
    if args.vector {
        let outputs = args.out.join("outputs");
        let outputs = (!args.baseline).then_some(outputs.as_path());
        let opts = floorplan::VectorOptions::houseexpo();
        super::vectorize::score_dataset(
            &args.data,
            outputs,
            &args.split,
            args.n,
            &args.out,
            &opts,
        )?;
    }
    Ok(())
}
