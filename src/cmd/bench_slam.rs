//! `ganslam bench --what slam`: the 2-D mapper on every corrected Radish log (Intel among them)
//! from seeded noisy odometry (the benchmark preset, issue 28), seeds 1..=N. Prints the table of
//! ATE (mean and max over seeds), the odometry's ATE, loop closures accepted and rejected and the
//! real-time factor on stderr, one JSON object per run on stdout; with `--images DIR` a picture
//! of each map (first seed) with its trajectory.
use std::path::{Path, PathBuf};

use anyhow::Context;
use ogm::io::{Overlay, write_png_preview};
use slam::benchmark::run_noisy_log;
use slam::{MapperConfig, OdometryNoise};

pub struct Options<'a> {
    pub input: &'a Path,
    pub config: &'a Path,
    pub seeds: u64,
    pub only: Option<&'a str>,
    pub images: Option<&'a Path>,
}

/// The logs to run: every `*.log.gz` / `*.log` of the folder, sorted, filtered by `only`.
fn logs(dir: &Path, only: Option<&str>) -> anyhow::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.to_string_lossy();
            (n.ends_with(".log.gz") || n.ends_with(".log"))
                && only.is_none_or(|o| o.split(',').any(|o| n.contains(o)))
        })
        .collect();
    v.sort();
    Ok(v)
}

fn short_name(p: &Path) -> String {
    let n = p
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    n.trim_end_matches(".gz")
        .trim_end_matches(".log")
        .trim_end_matches("-corrected")
        .to_string()
}

pub fn run(opts: &Options) -> anyhow::Result<()> {
    let input = opts.input;
    if !input.is_dir() {
        anyhow::bail!(
            "bench slam: {} is not a folder of CARMEN logs",
            input.display()
        );
    }
    let cfg = MapperConfig::load(opts.config)?;
    if let Some(dir) = opts.images {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let threads = rayon::current_num_threads();
    eprintln!(
        "| log | scans | beams | odometry ATE (m) | ATE mean (m) | ATE max (m) | loops accepted | rejected | wall ms/scan | × real time |"
    );
    eprintln!("|---|---|---|---|---|---|---|---|---|---|");
    for log in logs(input, opts.only)? {
        let name = short_name(&log);
        let mut rows = Vec::new();
        for seed in 1..=opts.seeds.max(1) {
            let run = run_noisy_log(&log, &cfg, &OdometryNoise::benchmark(seed))?;
            let stats = run.mapper.stats();
            let diag = run.diagnostics();
            println!(
                "{}",
                serde_json::json!({
                    "bench": "slam", "log": name, "seed": seed, "scans": run.scans,
                    "beams": run.beams, "nodes": stats.nodes,
                    "ate_rmse": run.ate.rmse, "ate_max": run.ate.max,
                    "odometry_ate_rmse": run.odometry_ate.rmse,
                    "loops_accepted": stats.loop_constraints,
                    "loops_rejected": stats.loop_rejected,
                    "loop_searches": stats.loop_searches,
                    "log_s": run.log_seconds, "processing_s": run.processing_seconds,
                    "realtime_factor": run.realtime_factor(), "threads": threads,
                    "cpu_s": run.cpu_seconds, "cpu_realtime_factor": run.cpu_realtime_factor(),
                    "bad_steps": diag.bad_steps, "first_bad_step": diag.first_bad_step,
                    "mean_score": diag.mean_score, "wrong_loops": diag.wrong_loops,
                })
            );
            if seed == 1
                && let Some(dir) = opts.images
            {
                let grid = run.mapper.render().to_trinary(&cfg.thresholds());
                let path: Vec<(f64, f64)> = run
                    .mapper
                    .nodes()
                    .iter()
                    .map(|n| (n.global.x, n.global.y))
                    .collect();
                write_png_preview(
                    dir.join(format!("slam-{name}.png")),
                    &grid,
                    &[Overlay::Polyline {
                        points: path,
                        color: [220, 30, 30],
                    }],
                )?;
            }
            rows.push(run);
        }
        let n = rows.len() as f64;
        let mean =
            |f: &dyn Fn(&slam::benchmark::NoisyRun) -> f64| rows.iter().map(f).sum::<f64>() / n;
        let ate_max = rows.iter().map(|r| r.ate.rmse).fold(0.0, f64::max);
        let rtf = rows
            .iter()
            .map(|r| r.realtime_factor().zip(r.cpu_realtime_factor()))
            .collect::<Option<Vec<(f64, f64)>>>()
            .map_or("— (no usable stamps)".to_string(), |v| {
                format!(
                    "{:.0} wall, {:.0} per CPU s",
                    v.iter().map(|x| x.0).sum::<f64>() / n,
                    v.iter().map(|x| x.1).sum::<f64>() / n
                )
            });
        eprintln!(
            "| {name} | {} | {} | {:.2} | {:.3} | {:.3} | {:.1} | {:.1} | {:.1} | {rtf} |",
            rows[0].scans,
            rows[0].beams,
            mean(&|r| r.odometry_ate.rmse),
            mean(&|r| r.ate.rmse),
            ate_max,
            mean(&|r| r.mapper.stats().loop_constraints as f64),
            mean(&|r| r.mapper.stats().loop_rejected as f64),
            mean(&|r| 1e3 * r.processing_seconds / r.scans as f64),
        );
    }
    eprintln!("({threads} threads; ATE: RMSE after SE(2) alignment, poses paired by scan index)");
    Ok(())
}
