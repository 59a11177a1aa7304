//! `ganslam bench --what cleaning`: the scorecard's sets (`gan::eval::sets`) generated from the
//! same test-split plans, a generator evaluated on each, and one table and picture grid.
use std::path::{Path, PathBuf};

use anyhow::Context;
use gan::eval::report::{GroupSummary, grid_image};
use gan::eval::sets::{SETS, table};
use gan::eval::{EvalOptions, Subject, run_eval};
use houseexpo::Split;
use ogm::io::{MapParams, load_image_as_map};

use crate::progress;

pub struct CleaningBench<'a> {
    pub plans: &'a Path,
    pub limit: usize,
    pub model: &'a Path,
    pub configs: &'a Path,
    pub work: &'a Path,
    pub out: &'a Path,
}

pub fn run(b: &CleaningBench) -> anyhow::Result<()> {
    let dev = gan::default_device();
    let cleaner = super::clean::load_cleaner(b.model, &dev)?;
    let mut rows: Vec<(&gan::eval::sets::BenchSet, GroupSummary)> = Vec::new();
    let mut pictures = Vec::new();
    for set in &SETS {
        let data = b.work.join(set.preset.trim_end_matches(".json"));
        generate_set(b, &b.configs.join(set.preset), &data)?;
        let subject = Subject::Model {
            cleaner: &cleaner,
            options: gan::clean::CleanOptions {
                mode: cleaner.default_mode(),
                ..gan::clean::CleanOptions::default()
            },
            name: b.model.display().to_string(),
            use_time: true,
        };
        let opts = EvalOptions {
            data: data.clone(),
            n: usize::MAX,
            ..EvalOptions::default()
        };
        let pb = progress::bar(0, "maps");
        pb.set_message(format!("eval {}", set.name));
        let report = run_eval(&opts, &subject, None, &data.join("eval"), &mut |_, i, n| {
            pb.set_length(n as u64);
            pb.set_position(i as u64);
        })?;
        pb.finish_and_clear();
        eprintln!("{}: {} windows", set.name, report.n);
        if let Some(name) = report.grids.get("grid_random.png").and_then(|v| v.first()) {
            pictures.push(load_triplet(&data, name)?);
        }
        rows.push((set, report.overall));
    }
    let md = format!(
        "# Cleaning scorecard\n\nModel `{}`; {} test-split plans of `{}`, 12 agents each, \
         native 256-cell windows (`ganslam bench --what cleaning`). Each cell is input → \
         output; bold marks the scores a set's error is judged by.\n\n{}\n\
         ![one window per set: input, output, truth](cleaning.png)\n",
        b.model.display(),
        b.limit,
        b.plans.display(),
        table(&rows)
    );
    let write = |name: &str, bytes: &[u8]| {
        let p = b.out.join(name);
        ogm::io::write_atomic(&p, bytes).with_context(|| format!("writing {}", p.display()))
    };
    write("cleaning.md", md.as_bytes())?;
    let json: Vec<_> = rows
        .iter()
        .map(|(s, g)| serde_json::json!({"set": s.name, "preset": s.preset, "judged_by": s.judged_by, "summary": g}))
        .collect();
    write("cleaning.json", &serde_json::to_vec_pretty(&json)?)?;
    let (w, h, px) = grid_image(&pictures, 192);
    gan::eval::report::save_gray_png(&b.out.join("cleaning.png"), w, h, px)?;
    print!("{md}");
    Ok(())
}

/// Generate (or resume) one set from the test split.
fn generate_set(b: &CleaningBench, config: &Path, data: &Path) -> anyhow::Result<()> {
    let resolved = agent::GenerateConfig::load(config)
        .with_context(|| format!("loading config {}", config.display()))?;
    let (jobs, failures) = agent::select_plans(
        b.plans,
        Split::Test,
        Some(b.limit),
        resolved.config.test_fraction,
    )?;
    let n = jobs.len() * resolved.config.agents.len();
    let pb = progress::bar(n as u64, "pairs");
    pb.set_message(format!("generate {}", config.display()));
    let opts = agent::RunOptions {
        out: data.to_path_buf(),
        workers: None,
    };
    agent::generate(&resolved, &jobs, failures, &opts, &|k| pb.inc(k))?;
    pb.finish_and_clear();
    Ok(())
}

/// A window's input, the model's output and the truth, as the eval wrote them.
fn load_triplet(data: &Path, name: &str) -> anyhow::Result<[ogm::TrinaryGrid; 3]> {
    let load = |p: PathBuf| -> anyhow::Result<ogm::TrinaryGrid> {
        Ok(load_image_as_map(&p, &MapParams::new(0.05))
            .with_context(|| format!("reading {}", p.display()))?
            .to_trinary())
    };
    let file = format!("{name}.png");
    Ok([
        load(data.join("testA").join(&file))?,
        load(data.join("eval/outputs").join(&file))?,
        load(data.join("pairedB").join(&file))?,
    ])
}
