//! `ganslam bench --what <name>`: speed benchmarks (never timed tests). Each benchmark prints a
//! human summary on stderr and one JSON object on stdout. To add one, add a `What` variant and a
//! function below.
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use houseexpo::{PlanSource, RasterOptions, rasterize};
use rayon::prelude::*;

use crate::progress;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum What {
    /// Stream, parse, validate and rasterize every plan of a HouseExpo json.tar.gz (no writing).
    Houseexpo,
    /// Simulator: scans/s and steps/s per preset, 1 and 2 threads (--input: a plan folder; default the 45 sample plans).
    Sim,
    /// Cleaning scorecard: every single-error set and the two headline sets generated from
    /// --limit test-split plans of --input (default 20), --model evaluated on each; table and
    /// picture grid written to --out.
    Cleaning,
    /// 2-D mapper on every corrected Radish log from seeded noisy odometry (--input: the log folder; default ../shared/data/real/carmen/radish).
    Slam,
    /// Realism: SSIM of simulated maps of the drawn Intel and lab_a plans against the real maps
    /// (ours vs PseudoSLAM's presets, --seeds runs each); table and pictures written to --out.
    Realism,
}

#[derive(clap::Args)]
pub struct Args {
    /// Which benchmark.
    #[arg(long, value_enum)]
    what: What,
    /// Input data; without it each benchmark takes its own from the shared data folder
    /// (houseexpo, cleaning: houseexpo-full/json.tar.gz; sim: houseexpo/json; slam:
    /// real/carmen/radish) and skips with a message where that is absent.
    #[arg(long)]
    input: Option<PathBuf>,
    /// Metres per cell for rasterizing.
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Stop after this many plans.
    #[arg(long)]
    limit: Option<usize>,
    /// Print at most this many failures (sorted).
    #[arg(long, default_value_t = 20)]
    show_invalid: usize,
    /// Generator weights (cleaning).
    #[arg(long, default_value = "models/cpu-small/generator.bpk")]
    model: PathBuf,
    /// Datasets of the cleaning sets (generated once, resumed after).
    #[arg(long, default_value = "target/bench-cleaning")]
    work: PathBuf,
    /// Where the cleaning table and picture go.
    #[arg(long, default_value = "docs/benchmarks")]
    out: PathBuf,
    /// slam: noise seeds 1..=N per log.
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// slam: mapper config.
    #[arg(long, default_value = "configs/slam/carmen.json")]
    config: PathBuf,
    /// slam: only the logs whose file name contains one of these (comma-separated).
    #[arg(long)]
    only: Option<String>,
    /// slam: write a picture of each map (first seed) into this folder.
    #[arg(long)]
    images: Option<PathBuf>,
}

impl Args {
    /// `--input`, or `shared` inside the shared data folder (`None` after a SKIP line).
    fn input_or(&self, shared: &str) -> Option<PathBuf> {
        let what = format!("bench {:?}", self.what).to_lowercase();
        self.input
            .clone()
            .or_else(|| ogm::shared_data::path_or_skip(shared, &what))
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    const PLANS: &str = "houseexpo-full/json.tar.gz";
    let input = match args.what {
        What::Houseexpo | What::Cleaning => args.input_or(PLANS),
        What::Sim => args.input_or("houseexpo/json"),
        What::Slam => args.input_or("real/carmen/radish"),
        What::Realism => Some(PathBuf::new()), // its pairs come from the shared folder
    };
    let Some(input) = input else {
        return Ok(());
    };
    match args.what {
        What::Houseexpo => houseexpo(&args, &input),
        What::Sim => super::bench_sim::run(&input, args.limit),
        What::Cleaning => super::bench_cleaning::run(&super::bench_cleaning::CleaningBench {
            plans: &input,
            limit: args.limit.unwrap_or(20),
            model: &args.model,
            configs: std::path::Path::new("configs/generate"),
            work: &args.work,
            out: &args.out,
        }),
        What::Slam => super::bench_slam::run(&super::bench_slam::Options {
            input: &input,
            config: &args.config,
            seeds: args.seeds,
            only: args.only.as_deref(),
            images: args.images.as_deref(),
        }),
        What::Realism => super::bench_realism::run(&super::bench_realism::Options {
            runs: args.seeds as usize,
            out: &args.out,
        }),
    }
}

fn houseexpo(args: &Args, input: &std::path::Path) -> anyhow::Result<()> {
    let source = PlanSource::open(input)
        .with_context(|| format!("bench houseexpo: plans from {}", input.display()))?;
    let limit = args.limit.unwrap_or(usize::MAX);
    let threads = rayon::current_num_threads();

    // Baseline, same run: decompress + untar only, one thread (the floor of any streamed job).
    let t0 = Instant::now();
    let mut bytes = 0usize;
    let mut members = 0usize;
    for raw in source.iter_raw().take(limit) {
        bytes += raw?.bytes.len();
        members += 1;
    }
    let stream_s = t0.elapsed().as_secs_f64();

    let opts = RasterOptions {
        resolution: args.resolution,
        ..RasterOptions::default()
    };
    let pb = progress::bar(members as u64, "plans");
    pb.set_message("parse+validate+rasterize");
    let invalid = AtomicUsize::new(0);
    let not_strict = AtomicUsize::new(0);
    let examples: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let t1 = Instant::now();
    let (ok, cells, free) = source
        .iter_raw()
        .take(limit)
        .par_bridge()
        .map(|item| {
            pb.inc(1);
            let r = item.and_then(|raw| {
                let plan = raw.parse()?;
                if plan.validate_strict(&raw.origin).is_err() {
                    not_strict.fetch_add(1, Ordering::Relaxed);
                }
                rasterize(&plan, &opts)
            });
            match r {
                Ok(g) => (1usize, g.meta().len(), g.counts().1),
                Err(e) => {
                    invalid.fetch_add(1, Ordering::Relaxed);
                    if let Ok(mut v) = examples.lock() {
                        v.push(e.to_string());
                    }
                    (0, 0, 0)
                }
            }
        })
        .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2));
    let total_s = t1.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let invalid = invalid.into_inner();
    let mut examples = examples.into_inner().unwrap_or_default();
    examples.sort();
    for e in examples.iter().take(args.show_invalid) {
        eprintln!("invalid: {e}");
    }
    let not_strict = not_strict.into_inner();
    let n = ok + invalid;
    eprintln!(
        "houseexpo: {n} plans ({:.1} MB JSON) from {} in {total_s:.2} s on {threads} threads = {:.0} plans/s \
         ({ok} rasterized, {invalid} invalid, {not_strict} valid but not strictly simple; {:.2} G cells at {} m/cell, {:.1} % free); \
         decompress+untar alone {stream_s:.2} s ({:.2}× of the total)",
        bytes as f64 / 1e6,
        input.display(),
        n as f64 / total_s.max(1e-9),
        cells as f64 / 1e9,
        args.resolution,
        100.0 * free as f64 / (cells.max(1)) as f64,
        stream_s / total_s.max(1e-9),
    );
    println!(
        "{}",
        serde_json::json!({
            "bench": "houseexpo",
            "input": input.display().to_string(),
            "threads": threads,
            "plans": n,
            "rasterized": ok,
            "invalid": invalid,
            "not_strictly_simple": not_strict,
            "json_bytes": bytes,
            "resolution": args.resolution,
            "cells": cells,
            "free_cells": free,
            "total_s": total_s,
            "plans_per_s": n as f64 / total_s.max(1e-9),
            "stream_only_s": stream_s,
        })
    );
    Ok(())
}
