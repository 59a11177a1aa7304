//! `ganslam bench --what realism`: the SSIM of simulated maps of the two drawn plans against the
//! real maps of those buildings (`agent::realism`), for our simulator preset and PseudoSLAM's.
use std::fmt::Write as _;
use std::path::Path;

use agent::realism::{RegisteredPlan, plan_ssim};
use agent::{AgentSpec, FrontierParams};
use anyhow::Context;
use ogm::align::{AlignOptions, align};
use ogm::{Thresholds, TrinaryGrid};

use crate::progress;

/// A real map and the drawn plan of the same building (`../shared/data/real/maps/`).
struct Pair {
    name: &'static str,
    map: &'static str,
    map_thresholds: Thresholds,
    plan: &'static str,
}

const PAIRS: [Pair; 2] = [
    Pair {
        name: "Intel",
        map: "real/maps/ipa_intel_map.png",
        // Its unknown is grey 230 (eval-real's --map-thresholds 0.4,0.05).
        map_thresholds: Thresholds {
            occupied: 0.4,
            free: 0.05,
        },
        plan: "real/maps/ipa_lab_intel.png",
    },
    Pair {
        name: "lab_a",
        map: "real/maps/ipa_lab_a.png",
        map_thresholds: Thresholds {
            occupied: 0.65,
            free: 0.196,
        },
        plan: "real/maps/ipa_lab_a_scan.png",
    },
];

/// Simulator presets compared, with the frontier agent's step budget (about the same path
/// length: 0.3 m steps for ours and the demo preset, 1 m for the gym's).
const PRESETS: [(&str, &str, usize); 4] = [
    ("ours (gan-slam.json)", "configs/sim/gan-slam.json", 900),
    (
        "ours, real-map look (gan-slam-real-local.json)",
        "configs/sim/gan-slam-real-local.json",
        900,
    ),
    (
        "PseudoSLAM gym (pseudoslam-gym.json)",
        "configs/sim/pseudoslam-gym.json",
        300,
    ),
    (
        "PseudoSLAM demo (pseudoslam-demo.json)",
        "configs/sim/pseudoslam-demo.json",
        900,
    ),
];

pub struct Options<'a> {
    pub runs: usize,
    pub out: &'a Path,
}

pub fn run(o: &Options) -> anyhow::Result<()> {
    let mut table = String::from(
        "| building | preset | runs | SSIM (mean) | min | max | coverage |\n|---|---|---:|---:|---:|---:|---:|\n",
    );
    let mut json = Vec::new();
    let mut pictures: Vec<(String, TrinaryGrid)> = Vec::new();
    for pair in &PAIRS {
        let (Some(map_path), Some(plan_path)) = (
            ogm::shared_data::path_or_skip(pair.map, "bench realism"),
            ogm::shared_data::path_or_skip(pair.plan, "bench realism"),
        ) else {
            continue;
        };
        let map = super::eval_real::load(&map_path, pair.map_thresholds)?;
        let plan = super::eval_real::load(&plan_path, Thresholds::default())?;
        let t0 = std::time::Instant::now();
        let a = align(&map, &plan, &AlignOptions::default()).with_context(|| {
            format!(
                "registering {} onto {}",
                plan_path.display(),
                map_path.display()
            )
        })?;
        eprintln!(
            "{}: plan registered in {:.1} s (scale {:.4}, residual {:.2} cells)",
            pair.name,
            t0.elapsed().as_secs_f64(),
            a.map_from_plan.scale,
            a.residual_cells
        );
        let reg = RegisteredPlan {
            id: pair.name,
            plan: &plan,
            map: &map,
            map_from_plan: &a.map_from_plan,
        };
        let reference = plan_ssim(&reg).unwrap_or(f64::NAN);
        let _ = writeln!(
            table,
            "| {} | the registered plan itself | — | {reference:.3} | | | |",
            pair.name
        );
        pictures.push((format!("{} real map", pair.name), map.clone()));
        for (label, preset, steps) in PRESETS {
            let cfg = sim::SimConfig::load(Path::new(preset))
                .with_context(|| format!("loading {preset}"))?;
            let spec = AgentSpec {
                policy: "frontier".into(),
                steps,
                severity: 1.0,
            };
            let pb = progress::bar(o.runs as u64, "runs");
            pb.set_message(format!("{} {label}", pair.name));
            let runs = reg.survey(&cfg, &spec, &FrontierParams::default(), 1, o.runs)?;
            pb.finish_and_clear();
            let s: Vec<f64> = runs.iter().map(|(r, _)| r.ssim).collect();
            let mean = s.iter().sum::<f64>() / s.len().max(1) as f64;
            let cov = runs.iter().map(|(r, _)| r.coverage).sum::<f64>() / s.len().max(1) as f64;
            let (lo, hi) = s
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            let _ = writeln!(
                table,
                "| {} | {label} | {} | **{mean:.3}** | {lo:.3} | {hi:.3} | {cov:.2} |",
                pair.name,
                s.len()
            );
            eprintln!(
                "{} {label}: SSIM {mean:.3} ({lo:.3}–{hi:.3}), coverage {cov:.2}",
                pair.name
            );
            json.push(serde_json::json!({
                "building": pair.name, "preset": preset, "steps": steps,
                "ssim_mean": mean, "runs": runs.iter().map(|(r, _)| r).collect::<Vec<_>>(),
                "plan_ssim": reference,
            }));
            if let Some((_, first)) = runs.into_iter().next() {
                pictures.push((format!("{} {label}", pair.name), first));
            }
        }
    }
    if json.is_empty() {
        eprintln!("bench realism: no shared data; nothing measured");
        return Ok(());
    }
    std::fs::create_dir_all(o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let png = o.out.join("realism.png");
    write_strip(&png, &pictures)?;
    let md = format!(
        "# Realism: simulated against real maps (SSIM)\n\n\
         Written by `ganslam bench --what realism` ({} runs per preset). Each run explores the \
         drawn plan's raster world (`sim::World::from_raster`) with a frontier agent under the \
         preset, with the preset's error models. Its erroneous map is drawn on the real map's \
         grid through the plan's registration (`ogm::align`, as `eval-real`) and compared with \
         the real map by SSIM (11 × 11 Gaussian window, σ 1.5, map_saver greys), averaged over \
         the windows centred on cells the real map knows (`ogm::metrics::ssim::ssim_known`). \
         The paper reports 0.49 for its simulator and 0.40 for the original PseudoSLAM against \
         RTAB-Map maps.\n\n{table}\n\
         How to read it: in map_saver greys free (254) and unknown (205) differ little, and two \
         uniform windows score about 0.98 against each other whatever their classes, so a run \
         that sees little of the building (the gym preset's 2 m laser) scores about as high as \
         a complete one, and drift that turns the map away from the real one costs more than \
         missing space. Read the SSIM with the coverage column.\n\n\
         ![the real map, then the first run of each preset, on the real map's grid](realism.png)\n",
        o.runs
    );
    let p = o.out.join("realism.md");
    ogm::io::write_atomic(&p, md.as_bytes()).with_context(|| format!("writing {}", p.display()))?;
    let p = o.out.join("realism.json");
    ogm::io::write_atomic(&p, &serde_json::to_vec_pretty(&json)?)
        .with_context(|| format!("writing {}", p.display()))?;
    println!("{}", serde_json::to_string(&json)?);
    eprintln!("{table}");
    Ok(())
}

/// The maps side by side (each scaled to 240 cells high), as one map picture.
fn write_strip(path: &Path, maps: &[(String, TrinaryGrid)]) -> anyhow::Result<()> {
    let h = 240usize;
    let gap = 6;
    let widths: Vec<usize> = maps
        .iter()
        .map(|(_, g)| (g.width() * h / g.height().max(1)).max(1))
        .collect();
    let total: usize = widths.iter().map(|w| w + gap).sum();
    let meta = ogm::GridMeta::new(total.max(1), h, 0.05, ogm::Pose2::default());
    let mut canvas = TrinaryGrid::new(meta, ogm::Cell::Free);
    let mut x0 = 0;
    for ((_, g), &w) in maps.iter().zip(&widths) {
        for y in 0..h {
            for x in 0..w {
                let c = g.get(x * g.width() / w, y * g.height() / h).copied();
                canvas.set(x0 + x, y, c.unwrap_or(ogm::Cell::Unknown));
            }
        }
        x0 += w + gap;
    }
    ogm::io::write_png_preview(path, &canvas, &[])
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
