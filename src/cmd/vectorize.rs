//! `ganslam vectorize`: a map's vector floor plan (GeoJSON, SVG, DXF), optionally scored
//! against a true polygon; or, with --dataset, vector scores over a generated dataset.
use std::path::{Path, PathBuf};

use anyhow::Context;
use floorplan::score::{ScoreParams, Scores, score};
use floorplan::{VectorOptions, VectorPlan, truth, vectorize_to_dir};

#[derive(clap::Args)]
pub struct Args {
    /// Input map: a map_server YAML, or a bare PNG/PGM (then --resolution applies).
    #[arg(required_unless_present = "dataset")]
    map: Option<PathBuf>,
    /// Output folder: plan.geojson, plan.svg, plan.dxf (with --dataset: vector_scores.json/.md).
    #[arg(long)]
    out: PathBuf,
    /// Metres per pixel of a bare image input.
    #[arg(long, default_value_t = 0.05)]
    resolution: f64,
    /// Score the plan against a true polygon (`pairedB_poly/<name>.geojson` of a dataset).
    #[arg(long, conflicts_with = "dataset")]
    score: Option<PathBuf>,
    /// Score a generated dataset instead: its truth rasters (pairedB/) and inputs, and with
    /// --outputs the cleaned maps (`ganslam eval`'s REPORT/outputs/).
    #[arg(long, conflicts_with = "map")]
    dataset: Option<PathBuf>,
    /// Cleaned maps `<name>.png` to score with --dataset.
    #[arg(long, requires = "dataset")]
    outputs: Option<PathBuf>,
    /// Split to score with --dataset.
    #[arg(long, default_value = "test")]
    split: String,
    /// At most this many samples with --dataset.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Where wall surfaces lie relative to the free/non-free cell edge, in cells, positive into
    /// the non-free cell (docs/vector.md). Default 0 for a map; −0.5 (HouseExpo's raster rule,
    /// which every generated sample follows) with --dataset.
    #[arg(long, allow_hyphen_values = true)]
    boundary_offset: Option<f64>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if let Some(data) = &args.dataset {
        let opts = with_offset(VectorOptions::houseexpo(), args.boundary_offset);
        return score_dataset(
            data,
            args.outputs.as_deref(),
            &args.split,
            args.n,
            &args.out,
            &opts,
        );
    }
    let opts = with_offset(VectorOptions::default(), args.boundary_offset);
    let Some(map) = &args.map else {
        anyhow::bail!("give a MAP or --dataset");
    };
    let t0 = std::time::Instant::now();
    let (plan, files) = vectorize_to_dir(map, args.resolution, &args.out, &opts)?;
    report_plan(map, &plan, t0.elapsed().as_secs_f64(), &files);
    if let Some(t) = &args.score {
        let truth = truth::read(t)?;
        print_scores(&score(&plan, &truth, &ScoreParams::default()));
    }
    Ok(())
}

fn with_offset(opts: VectorOptions, offset: Option<f64>) -> VectorOptions {
    VectorOptions {
        boundary_offset_cells: offset.unwrap_or(opts.boundary_offset_cells),
        ..opts
    }
}

/// Vectorise a cleaned map into `out` and say what was written (`clean --vector`).
pub fn vectorize_cleaned(map: &Path, resolution: f64, out: &Path) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let (plan, files) = vectorize_to_dir(map, resolution, out, &VectorOptions::default())?;
    report_plan(map, &plan, t0.elapsed().as_secs_f64(), &files);
    Ok(())
}

fn report_plan(map: &Path, plan: &VectorPlan, secs: f64, files: &[PathBuf]) {
    eprintln!(
        "{} vectorised in {secs:.3} s: free {:.2} m² in {} polygon(s), {} walls, {} rooms, {} doors → {}",
        map.display(),
        plan.free_area_m2(),
        plan.free.len(),
        plan.walls.len(),
        plan.rooms.len(),
        plan.doors.len(),
        files
            .iter()
            .map(|f| f.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
}

fn print_scores(s: &Scores) {
    println!(
        "polygon IoU {:.3}, wall F1 {:.3} (P {:.3}, R {:.3}; {} walls vs {}), corner F1 {:.3}, rooms {} vs {}",
        s.iou,
        s.walls.f1(),
        s.walls.precision(),
        s.walls.recall(),
        s.walls.predicted,
        s.walls.truth,
        s.corners.f1(),
        s.rooms_predicted,
        s.rooms_true.map_or("?".into(), |n| n.to_string()),
    );
}

/// Vector scores of a dataset (and of cleaned outputs) → OUT/vector_scores.{json,md}.
pub fn score_dataset(
    data: &Path,
    outputs: Option<&Path>,
    split: &str,
    n: usize,
    out: &Path,
    opts: &VectorOptions,
) -> anyhow::Result<()> {
    let bar = crate::progress::bar(0, "maps");
    bar.set_message("vectorising");
    let mut progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let report = floorplan::score_dataset(data, outputs, split, n, opts, &mut progress)?;
    bar.finish();
    let json = serde_json::to_string_pretty(&report.to_json())? + "\n";
    for (name, text) in [
        ("vector_scores.json", json),
        ("vector_scores.md", report.to_markdown()),
    ] {
        let p = out.join(name);
        ogm::io::write_atomic(&p, text.as_bytes())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    print!("{}", report.to_markdown());
    println!("vector scores: {}", out.join("vector_scores.md").display());
    Ok(())
}
