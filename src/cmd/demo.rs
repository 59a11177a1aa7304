//! `ganslam demo --out DIR`: the whole pipeline at small scale on the bundled data, one stage per
//! subcommand run in-process with the same arguments a user would type:
//!
//! 1. `render` the bundled HouseExpo plans (clean floor plans),
//! 2. `simulate` one exploration episode with the paper's five SLAM errors,
//! 3. `generate` erroneous/clean pairs with exploration agents,
//! 4. `eval` the shipped generator on the held-out pairs (inputs and outputs scored alike),
//!    and `bench --what cleaning` its scorecard on each error set of two held-out plans,
//! 5. `map` the bundled Intel laser-log piece, cleaning the map with the shipped generator,
//! 6. `eval-agent`: coverage of random, frontier and the shipped learned policy,
//! 7. `simulate-3d` a VLP-16 survey of a bundled plan, and `map` its clouds with the 3-D front
//!    end, scored against the true poses and the plan,
//! 8. `vectorize` the cleaned Intel map and the simulated episode's clean map (GeoJSON, SVG,
//!    DXF under `DIR/vector/`),
//!
//! then writes `DIR/report.md` with each stage's outcome, timings, tables and pictures.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::FromArgMatches;

mod report;
use report::report_markdown;

/// Held-out bundled plans the scorecard stage generates its error sets from.
const SCORECARD_PLANS: usize = 2;

#[derive(clap::Args)]
pub struct Args {
    /// Output folder (created; an existing demo folder's stage folders are overwritten, any
    /// other existing folder needs --force).
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    /// Write into an existing --out that is not a demo folder (its files are kept).
    #[arg(long)]
    force: bool,
    /// Bundled plans to use.
    #[arg(long, default_value = "houseexpo/samples")]
    plans: PathBuf,
    /// Shipped generator.
    #[arg(long, default_value = "models/cpu-small/generator.bpk")]
    model: PathBuf,
    /// Training recipe of the demo's short `train` stage (the shipped model's preset).
    #[arg(long, default_value = "configs/gan/cpu-small.json")]
    recipe: PathBuf,
    /// Shipped learned exploration policy.
    #[arg(long, default_value = "models/ppo-small/policy.bpk")]
    agent: PathBuf,
    /// Bundled CARMEN laser-log piece to map.
    #[arg(long, default_value = "slam/data/intel_head150.gfs.log")]
    log: PathBuf,
    /// Bundled plan of the synthetic 3-D LiDAR survey.
    #[arg(
        long,
        default_value = "houseexpo/samples/3a977bda0c177c31c8c64e8076562d5a.json"
    )]
    survey_plan: PathBuf,
    /// Plans used for the paired dataset.
    #[arg(long, default_value_t = 10)]
    limit: usize,
    /// Seed of every random choice in the demo.
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

/// Parse a subcommand's `Args` from words, exactly as the CLI would.
fn parse<A: clap::Args + FromArgMatches>(
    name: &'static str,
    words: &[String],
) -> anyhow::Result<A> {
    let cmd = A::augment_args(clap::Command::new(name));
    let matches = cmd
        .try_get_matches_from(std::iter::once(name.to_string()).chain(words.iter().cloned()))
        .with_context(|| format!("demo: bad arguments for `{name}`"))?;
    Ok(A::from_arg_matches(&matches)?)
}

fn words(parts: &[&dyn AsRef<std::ffi::OsStr>]) -> Vec<String> {
    parts
        .iter()
        .map(|p| p.as_ref().to_string_lossy().into_owned())
        .collect()
}

struct Stage {
    name: &'static str,
    command: String,
    seconds: f64,
    outcome: Result<(), String>,
}

fn run_stage<A: clap::Args + FromArgMatches>(
    stages: &mut Vec<Stage>,
    name: &'static str,
    w: Vec<String>,
    run: fn(A) -> anyhow::Result<()>,
) -> bool {
    run_labelled_stage(stages, name, name, w, run)
}

/// [`run_stage`] for a subcommand the demo runs twice: `name` labels the report's row.
fn run_labelled_stage<A: clap::Args + FromArgMatches>(
    stages: &mut Vec<Stage>,
    name: &'static str,
    command: &'static str,
    w: Vec<String>,
    run: fn(A) -> anyhow::Result<()>,
) -> bool {
    eprintln!("\n== demo stage: ganslam {command} {}", w.join(" "));
    let t = Instant::now();
    let outcome = parse::<A>(command, &w)
        .and_then(run)
        .map_err(|e| format!("{e:#}"));
    if let Err(e) = &outcome {
        eprintln!("   stage `{name}` failed: {e}");
    }
    let ok = outcome.is_ok();
    stages.push(Stage {
        name,
        command: format!("ganslam {command} {}", w.join(" ")),
        seconds: t.elapsed().as_secs_f64(),
        outcome,
    });
    ok
}

fn count_files(dir: &Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .filter(|e| e.path().extension().is_some_and(|x| x == ext))
                .count()
        })
        .unwrap_or(0)
}

/// A report file's Markdown, with headings pushed down one level, if it exists.
fn embed_markdown(path: &Path, rel_prefix: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut out = String::new();
    for line in text.lines() {
        let line = if line.starts_with('#') {
            format!("#{line}")
        } else {
            line.to_string()
        };
        // Image links inside the embedded report are relative to its own folder.
        out.push_str(
            &line
                .replace("](", &format!("]({rel_prefix}/"))
                .replace(&format!("]({rel_prefix}/http"), "](http"),
        );
        out.push('\n');
    }
    Some(out)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let out = &args.out;
    let _claimed = crate::cmd::claim_out(out, "demo", args.force)?;
    if !args.plans.exists() {
        bail!(
            "{}: bundled plans not found; run the demo from the repository root or pass --plans",
            args.plans.display()
        );
    }
    let seed = args.seed.to_string();
    let mut stages = Vec::new();

    // 1. Clean floor plans.
    let render_dir = out.join("render");
    run_stage(
        &mut stages,
        "render",
        words(&[&args.plans, &"--resolution", &"0.05", &"--out", &render_dir]),
        super::render::run,
    );

    // 2. One episode with every SLAM error, on the first bundled plan.
    let first_plan = first_json(&args.plans)?;
    let sim_dir = out.join("simulate");
    run_stage(
        &mut stages,
        "simulate",
        words(&[
            &first_plan,
            &"--config",
            &"configs/sim/gan-slam.json",
            &"--steps",
            &"300",
            &"--seed",
            &seed,
            &"--out",
            &sim_dir,
        ]),
        super::simulate::run,
    );

    // 3. Paired dataset.
    let data_dir = out.join("dataset");
    let sheet = out.join("pairs.png");
    let limit = args.limit.to_string();
    let generated = run_stage(
        &mut stages,
        "generate",
        words(&[
            &"--plans",
            &args.plans,
            &"--split",
            &"all",
            &"--config",
            &"configs/generate/gan-slam-native256.json",
            &"--out",
            &data_dir,
            &"--limit",
            &limit,
            &"--sheet",
            &sheet,
        ]),
        super::generate::run,
    );

    // 3b. Training: a short run of the shipped recipe on the demo's own pairs (resized to the
    // recipe's tile size), so a fresh machine shows training and its loss curve too.
    if generated {
        run_stage(
            &mut stages,
            "train",
            words(&[
                &"--data",
                &data_dir,
                &"--config",
                &args.recipe,
                &"--max-iters",
                &"300",
                &"--supervised-iters",
                &"260",
                &"--out",
                &out.join("train"),
                &"--force",
            ]),
            super::train::run,
        );
    }

    // 4. Shipped generator vs the uncleaned inputs, on held-out pairs (the test split if it has
    // samples; the shipped model never saw any of these plans either way).
    let split = if count_files(&data_dir.join("testA"), "png") > 0 {
        "test"
    } else {
        "train"
    };
    let eval_dir = out.join("eval");
    if generated {
        run_stage(
            &mut stages,
            "eval",
            words(&[
                &"--model",
                &args.model,
                &"--data",
                &data_dir,
                &"--split",
                &split,
                &"--n",
                &"200",
                &"--out",
                &eval_dir,
                &"--seed",
                &seed,
            ]),
            super::eval::run,
        );
    }

    // 4b. The scorecard per error set: each single-error preset and the two headline sets
    // generated from held-out bundled plans, the shipped generator scored on each.
    let scorecard_plans = SCORECARD_PLANS.to_string();
    run_labelled_stage(
        &mut stages,
        "scorecard",
        "bench",
        words(&[
            &"--what",
            &"cleaning",
            &"--input",
            &args.plans,
            &"--limit",
            &scorecard_plans,
            &"--model",
            &args.model,
            &"--work",
            &out.join("scorecard/sets"),
            &"--out",
            &out.join("scorecard"),
        ]),
        super::bench::run,
    );

    // 5. Map the bundled real laser log (corrected poses + seeded odometry noise), cleaned.
    let map_dir = out.join("map");
    run_stage(
        &mut stages,
        "map",
        words(&[
            &args.log,
            &"--config",
            &"configs/slam/carmen.json",
            &"--out",
            &map_dir,
            &"--model",
            &args.model,
            &"--add-odometry-noise",
            &"--noise-seed",
            &seed,
        ]),
        super::map::run,
    );

    // 6. Exploration policies, the shipped learned agent included, 200 steps on every plan.
    let policies = format!("random,frontier,learned:{}", args.agent.display());
    run_stage(
        &mut stages,
        "eval-agent",
        words(&[
            &"--plans",
            &args.plans,
            &"--split",
            &"all",
            &"--policies",
            &policies,
            &"--steps",
            &"200",
            &"--seed",
            &seed,
            &"--out",
            &out.join("explore.json"),
        ]),
        super::eval_agent::run,
    );

    // 7. A synthetic VLP-16 survey of a bundled plan, mapped by the 3-D front end into the same
    // 2-D mapper, cleaned, and scored against the true poses and the plan.
    let survey_dir = out.join("survey3d");
    let surveyed = run_stage(
        &mut stages,
        "simulate-3d",
        words(&[
            &args.survey_plan,
            &"--config",
            &"configs/sim3d/vlp16-survey.json",
            &"--seed",
            &seed,
            &"--out",
            &survey_dir,
        ]),
        super::simulate_3d::run,
    );
    if surveyed {
        run_labelled_stage(
            &mut stages,
            "map-3d",
            "map",
            words(&[
                &survey_dir,
                &"--config",
                &"configs/slam/vlp16.json",
                &"--out",
                &out.join("map3d"),
                &"--model",
                &args.model,
                &"--reference",
                &survey_dir.join("poses_true.tum"),
                &"--truth",
                &survey_dir.join("truth.yaml"),
            ]),
            super::map::run,
        );
    }

    // 8. Vector floor plans (GeoJSON, SVG, DXF) of the cleaned Intel map and of the simulated
    // episode's clean map.
    for (name, map, dir) in [
        (
            "vectorize-map",
            map_dir.join("map_clean.yaml"),
            out.join("vector/intel"),
        ),
        (
            "vectorize-sim",
            sim_dir.join("clean.yaml"),
            out.join("vector/simulate"),
        ),
    ] {
        if map.is_file() {
            run_labelled_stage(
                &mut stages,
                name,
                "vectorize",
                words(&[&map, &"--out", &dir]),
                super::vectorize::run,
            );
        }
    }

    let report = report_markdown(&args, &stages, t0.elapsed().as_secs_f64());
    let path = out.join("report.md");
    ogm::io::write_atomic(&path, report.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    let failed: Vec<_> = stages.iter().filter(|s| s.outcome.is_err()).collect();
    eprintln!(
        "\ndemo: {} stages, {} failed, {:.1} s → {}",
        stages.len(),
        failed.len(),
        t0.elapsed().as_secs_f64(),
        path.display()
    );
    if !failed.is_empty() {
        bail!(
            "demo stages failed: {}",
            failed.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}

fn first_json(dir: &Path) -> anyhow::Result<PathBuf> {
    if dir.is_file() {
        return Ok(dir.to_path_buf());
    }
    let mut plans: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    plans.sort();
    plans
        .into_iter()
        .next()
        .with_context(|| format!("{}: no .json plans", dir.display()))
}
