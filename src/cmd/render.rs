//! `ganslam render`: HouseExpo plans → clean map_server maps (`<id>.pgm` + `<id>.yaml`) and a
//! PNG preview each, in parallel. Bad plans are skipped, listed at the end, and make the
//! command exit non-zero; every file is written atomically.
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, bail};
use houseexpo::{PlanSource, RasterOptions, RawPlan, Split, rasterize};
use ogm::io::{SaveOptions, save_map, write_png_preview};
use rayon::prelude::*;

use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    /// A plan `.json`, a folder of them, or a HouseExpo `json.tar.gz` (streamed, not extracted).
    input: PathBuf,
    /// Metres per cell (HouseExpo renders use 0.01, the simulator 1/16–1/25).
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Output folder (created if missing; an existing one must be a `render` output).
    #[arg(long)]
    out: PathBuf,
    /// Write into an existing --out that is not this command's own output (files already
    /// there are kept; never a file or a device).
    #[arg(long)]
    force: bool,
    /// Official split to render: train, test or all. Lists are looked up in `splits/` next to
    /// the input (train.txt/test.txt or map_id_train.txt/map_id_test.txt).
    #[arg(long, default_value = "all")]
    split: Split,
    /// Occupied border in cells around each plan (HouseExpo's `border_pad`).
    #[arg(long, default_value_t = 1)]
    border: usize,
    /// Render at most this many plans (the first ones in the input's order).
    #[arg(long)]
    limit: Option<usize>,
    /// Skip plans whose YAML and preview already exist in OUT (resume an interrupted run).
    #[arg(long)]
    skip_existing: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = RasterOptions {
        resolution: args.resolution,
        border_cells: args.border,
        ..RasterOptions::default()
    };
    if !(opts.resolution.is_finite() && opts.resolution > 0.0) {
        bail!(
            "--resolution {}: expected a positive number of metres per cell",
            args.resolution
        );
    }
    let source = PlanSource::open(&args.input)?.with_split(args.split)?;
    let _out = crate::cmd::claim_out(&args.out, "render", args.force)?;

    let total = match (source.len_hint(), args.limit) {
        (Some(n), Some(k)) => Some(n.min(k)),
        (n, k) => n.or(k),
    };
    let pb = progress::bar(total.unwrap_or(0) as u64, "plans");
    pb.set_message("render");
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let start = Instant::now();

    let stream = source.iter_raw().take(args.limit.unwrap_or(usize::MAX));
    let rendered: usize = stream
        .inspect(|_| {
            if total.is_none() {
                pb.inc_length(1);
            }
        })
        .par_bridge()
        .map(|item| {
            let result = item
                .map_err(anyhow::Error::from)
                .and_then(|raw| render_one(&raw, &opts, &args).with_context(|| raw.origin.clone()));
            pb.inc(1);
            match result {
                Ok(n) => n,
                Err(e) => {
                    if let Ok(mut f) = failures.lock() {
                        f.push(format!("{e:#}"));
                    }
                    0
                }
            }
        })
        .sum();
    pb.finish_and_clear();

    let secs = start.elapsed().as_secs_f64();
    let mut failures = failures.into_inner().unwrap_or_default();
    failures.sort();
    eprintln!(
        "rendered {rendered} plans, {} failed, in {secs:.2} s ({:.1} plans/s) at {} m/cell → {}",
        failures.len(),
        rendered as f64 / secs.max(1e-9),
        args.resolution,
        args.out.display()
    );
    if !failures.is_empty() {
        eprintln!("failed plans:");
        for f in &failures {
            eprintln!("  {f}");
        }
        bail!("{} plan(s) failed (listed above)", failures.len());
    }
    Ok(())
}

/// Parse, validate, rasterize and write one plan; returns 1 when written, 0 when skipped.
fn render_one(raw: &RawPlan, opts: &RasterOptions, args: &Args) -> anyhow::Result<usize> {
    let plan = raw.parse()?;
    // Validation guarantees the id is a plain file name.
    let yaml = args.out.join(format!("{}.yaml", plan.id));
    let png = args.out.join(format!("{}.png", plan.id));
    if args.skip_existing && yaml.is_file() && png.is_file() {
        return Ok(0);
    }
    let grid = rasterize(&plan, opts)?;
    save_map(&yaml, &grid, &SaveOptions::default())?;
    write_png_preview(&png, &grid, &[])?;
    Ok(1)
}
