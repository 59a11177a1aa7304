//! `ganslam eval-real --map REAL --plan PLAN [--model M] --out DIR`: a real SLAM map (and its
//! cleaned version) scored against a clean plan of the same building, registered by a
//! similarity transform (`gan::eval::real`, `ogm::align`).
use std::path::{Path, PathBuf};

use anyhow::Context;
use gan::eval::real::{RealCleaner, run_eval_real};
use ogm::align::AlignOptions;
use ogm::io::MapParams;
use ogm::{Thresholds, TrinaryGrid};

#[derive(clap::Args)]
pub struct Args {
    /// The real map: a map_server YAML, or a bare PNG/PGM (classified with --map-thresholds).
    #[arg(long)]
    map: PathBuf,
    /// A clean plan of the same building (YAML or image, classified with --plan-thresholds);
    /// any scale, rotation, margin or crop, possibly mirrored.
    #[arg(long)]
    plan: PathBuf,
    /// Generator weights to clean the map with before scoring it too.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Report folder: report.json, report.md, truth.png, overlay.png (and cleaned.png).
    #[arg(long)]
    out: PathBuf,
    /// Occupied and free thresholds (map_server's occupied_thresh, free_thresh) for a bare
    /// map image, e.g. `0.4,0.05` for ipa_intel_map.png's grey-230 unknown.
    #[arg(long, value_parser = parse_thresholds, default_value = "0.65,0.196")]
    map_thresholds: Thresholds,
    /// As --map-thresholds, for a bare plan image.
    #[arg(long, value_parser = parse_thresholds, default_value = "0.65,0.196")]
    plan_thresholds: Thresholds,
    /// Do not try the mirrored plan.
    #[arg(long)]
    no_mirror: bool,
    /// Refuse when the registered plan's walls lie farther than this from the map's walls on
    /// average (cells).
    #[arg(long, default_value_t = AlignOptions::default().max_residual_cells)]
    max_residual: f64,
    #[command(flatten)]
    clean: super::clean::CleanFlags,
}

fn parse_thresholds(s: &str) -> Result<Thresholds, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e}; expected OCCUPIED,FREE such as 0.65,0.196"))?;
    match v[..] {
        [occupied, free] if (0.0..=1.0).contains(&free) && free < occupied && occupied <= 1.0 => {
            Ok(Thresholds { occupied, free })
        }
        _ => Err(format!(
            "`{s}`: expected OCCUPIED,FREE with 0 ≤ FREE < OCCUPIED ≤ 1, such as 0.65,0.196"
        )),
    }
}

/// A map or plan as a trinary grid, a bare image classified with `thresholds` at 0.05 m.
pub fn load(path: &Path, thresholds: Thresholds) -> anyhow::Result<TrinaryGrid> {
    let params = MapParams {
        thresholds,
        ..MapParams::new(0.05)
    };
    Ok(super::clean::load_any_map(path, &params)?.to_trinary())
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let map = load(&args.map, args.map_thresholds)?;
    let plan = load(&args.plan, args.plan_thresholds)?;
    let dev = gan::default_device();
    let cleaner = match &args.model {
        Some(p) => Some(super::clean::load_cleaner(p, &dev)?),
        None => None,
    };
    let real_cleaner = cleaner.as_ref().map(|c| RealCleaner {
        cleaner: c,
        options: args.clean.options(c),
        name: args
            .model
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
    });
    let opts = AlignOptions {
        allow_mirror: !args.no_mirror,
        max_residual_cells: args.max_residual,
        ..AlignOptions::default()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let t0 = std::time::Instant::now();
    let r = run_eval_real(
        (&args.map, &map),
        (&args.plan, &plan),
        real_cleaner.as_ref(),
        &opts,
        &args.out,
    )?;
    let t = &r.alignment.map_from_plan;
    eprintln!(
        "registered in {:.1} s: scale {:.4}, rotation {:.1}°, mirror {}, residual {:.2} cells, wall fit {:.3}",
        t0.elapsed().as_secs_f64(),
        t.scale,
        t.rotation.to_degrees(),
        t.mirror,
        r.alignment.residual_cells,
        r.alignment.fit
    );
    let line = |what: &str, s: &gan::eval::report::Scores| {
        println!(
            "{what}: wall F1 @1 {:.3}, @2 {:.3} (recall {:.3}), false walls {:.3}, leak {:.3}, free recall (hull) {:.3}",
            s.wall_f1_1, s.wall_f1_2, s.wall_recall_2, s.false_walls, s.leak, s.free_recall_hull
        )
    };
    line("raw map", &r.raw);
    if let Some(c) = &r.cleaned {
        line("cleaned", c);
    }
    println!("report: {}", args.out.join("report.md").display());
    Ok(())
}
