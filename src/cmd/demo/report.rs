//! The demo's `report.md`: each stage's outcome and timing, with the tables and pictures its
//! outputs hold.
use std::fmt::Write as _;
use std::path::Path;

use super::{Args, Stage, count_files, embed_markdown};

pub(super) fn report_markdown(args: &Args, stages: &[Stage], total: f64) -> String {
    let out = &args.out;
    let mut md = String::new();
    let _ = writeln!(md, "# ganslam demo report\n");
    let _ = writeln!(
        md,
        "The whole pipeline at small scale on the bundled data (seed {}), {:.1} s in total.\n",
        args.seed, total
    );
    let _ = writeln!(
        md,
        "| stage | command | time (s) | outcome |\n|---|---|---:|---|"
    );
    for s in stages {
        let outcome = match &s.outcome {
            Ok(()) => "ok".to_string(),
            Err(e) => format!("**failed**: {}", e.replace('|', "\\|").replace('\n', " ")),
        };
        let _ = writeln!(
            md,
            "| {} | `{}` | {:.1} | {} |",
            s.name, s.command, s.seconds, outcome
        );
    }

    let _ = writeln!(md, "\n## 1. Clean floor plans (`render`)\n");
    let rendered = count_files(&out.join("render"), "yaml");
    let _ = writeln!(
        md,
        "{rendered} plans rasterized at 0.05 m/cell into map_server PGM+YAML (`render/`)."
    );
    if let Some(png) = first_file(&out.join("render"), "png") {
        let _ = writeln!(md, "\n![a rendered plan](render/{png})");
    }

    let _ = writeln!(md, "\n## 2. One simulated episode (`simulate`)\n");
    let _ = writeln!(
        md,
        "Erroneous map (grey unknown, white free, black occupied) with the true (green) and \
         estimated (red) trajectories; `simulate/errors.json` lists every drawn error.\n"
    );
    if out.join("simulate/preview.png").exists() {
        let _ = writeln!(md, "![simulated episode](simulate/preview.png)");
    }

    let _ = writeln!(md, "\n## 3. Paired dataset (`generate`)\n");
    let d = out.join("dataset");
    let _ = writeln!(
        md,
        "trainA/trainB: {} / {} images, testA/testB: {} / {}, pairedB: {}.",
        count_files(&d.join("trainA"), "png"),
        count_files(&d.join("trainB"), "png"),
        count_files(&d.join("testA"), "png"),
        count_files(&d.join("testB"), "png"),
        count_files(&d.join("pairedB"), "png"),
    );
    if out.join("pairs.png").exists() {
        let _ = writeln!(
            md,
            "\nErroneous map | paired clean map:\n\n![pairs](pairs.png)"
        );
    }

    let _ = writeln!(md, "\n## 3b. A short training run (`train`)\n");
    let _ = writeln!(
        md,
        "300 iterations of the shipped recipe (`{}`: 260 of the supervised warm-up, then CUT with \
         QS-Attn, identity NCE and the paired term) on the demo's training pairs, from scratch. \
         Each panel is one loss (running mean, own scale): paired first, then NCE, G_GAN, D.\n",
        args.recipe.display()
    );
    if out.join("train/losses.png").exists() {
        let _ = writeln!(md, "![loss curves](train/losses.png)");
    }

    let _ = writeln!(md, "\n## 4. Cleaning with the shipped generator (`eval`)\n");
    if let Some(body) = embed_markdown(&out.join("eval/report.md"), "eval") {
        let _ = writeln!(md, "{body}");
    }

    let _ = writeln!(
        md,
        "\n## 4b. The scorecard per error set (`bench --what cleaning`)\n"
    );
    let _ = writeln!(
        md,
        "Each of the scorecard's sets (one SLAM error alone, or all, or none of the pose errors) \
         generated from {} held-out bundled plans (`n`: windows a set) and cleaned by the \
         shipped generator; a small sample of what `docs/benchmarks/cleaning.md` measures on \
         240 windows a set.\n",
        super::SCORECARD_PLANS
    );
    if let Some(body) = embed_markdown(&out.join("scorecard/cleaning.md"), "scorecard") {
        let _ = writeln!(md, "{body}");
    }

    let _ = writeln!(md, "\n## 5. Mapping the bundled Intel laser log (`map`)\n");
    let map_dir = out.join("map");
    for (file, caption) in [
        ("map.png", "raw map with trajectory"),
        ("map_clean.png", "GAN-cleaned map"),
    ] {
        if map_dir.join(file).exists() {
            let _ = writeln!(md, "![{caption}](map/{file})\n");
        }
    }
    if let Some(summary) = map_summary(&map_dir.join("report.json")) {
        let _ = writeln!(md, "{summary}");
    }

    let _ = writeln!(md, "\n## 6. Exploration agents (`eval-agent`)\n");
    if let Some(table) = explore_summary(&out.join("explore.json")) {
        let _ = writeln!(
            md,
            "Coverage of the plan's free area after 200 steps (gan-slam simulator, full error \
             severity, same start pose for every policy on a plan):\n\n{table}"
        );
    }
    let _ = writeln!(
        md,
        "\n## 7. A synthetic 3-D LiDAR survey, mapped (`simulate-3d`, `map`)\n"
    );
    let _ = writeln!(
        md,
        "The frontier agent drove a VLP-16 (16 rings, ±15°, 0.4° azimuth, 1 cm range noise) \
         through a bundled plan extruded to 2.7 m walls with boxes off the path; the clouds \
         (`survey3d/*.bin`, KITTI format) went through the 3-D front end (crop box, voxel grid, \
         GICP scan-to-scan and scan-to-submap, 3-D → 2-D scans) into the 2-D mapper, and the \
         map was cleaned by the shipped generator. The truth is the plan's clean map \
         (`survey3d/truth.png`, true path in green); maps are placed on it with the \
         trajectory's SE(2) alignment and scored on the cells it knows.\n"
    );
    for (file, caption) in [
        ("survey3d/truth.png", "the plan and the true path"),
        ("map3d/map.png", "3-D front end map with trajectory"),
        ("map3d/map_clean.png", "GAN-cleaned"),
        (
            "map3d/map_on_truth.png",
            "the map placed on the plan as scored (red: the plan's walls)",
        ),
    ] {
        if out.join(file).exists() {
            let _ = writeln!(md, "![{caption}]({file})\n");
        }
    }
    if let Some(summary) = map3d_summary(&out.join("map3d/report.json")) {
        let _ = writeln!(md, "{summary}");
    }
    md
}

/// The 3-D mapping stage's `report.json` (with its ground-truth scores) as tables.
fn map3d_summary(path: &Path) -> Option<String> {
    let r: slam::lidar3d::pipeline::CloudRunReport =
        serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    let mut md = String::from("| quantity | value |\n|---|---|\n");
    let p = &r.mean_points;
    let _ = writeln!(md, "| clouds | {} |", r.frames);
    let _ = writeln!(
        md,
        "| points per cloud: raw → cropped → voxelised (0.25 m) | {:.0} → {:.0} → {:.0} |",
        p.raw, p.cropped, p.voxelised
    );
    if let Some(k) = r.keyframes {
        let _ = writeln!(md, "| keyframes | {k} |");
    }
    let _ = writeln!(
        md,
        "| odometry per cloud (ms, this build and machine) | {:.1} |",
        r.mean_odometry_ms
    );
    let Some(gt) = &r.ground_truth else {
        return Some(md);
    };
    let _ = writeln!(
        md,
        "| ATE after SE(2) alignment (m), rmse / max | {:.3} / {:.3} |",
        gt.ate.rmse, gt.ate.max
    );
    let _ = writeln!(
        md,
        "| heading error rmse (°) | {:.2} |",
        gt.ate.rot_rmse_deg
    );
    if let Some(t) = &gt.truth {
        md.push_str("\n| map vs the plan | occupied IoU | free IoU | wall F1 (1 cell) |\n|---|---|---|---|\n");
        for (m, label) in [(&t.raw, "3-D front end"), (&t.clean, "cleaned")] {
            if let Some(m) = m {
                let _ = writeln!(
                    md,
                    "| {label} | {:.3} | {:.3} | {:.3} |",
                    m.occupied_iou, m.free_iou, m.wall_f1
                );
            }
        }
    }
    Some(md)
}

/// `eval-agent --out` JSON as a table.
fn explore_summary(path: &Path) -> Option<String> {
    let scores: Vec<agent::eval::PolicyScore> =
        serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    let mut t = String::from("| policy | episodes | coverage mean ± std |\n|---|---:|---|\n");
    for p in &scores {
        let _ = writeln!(
            t,
            "| {} | {} | {:.3} ± {:.3} |",
            p.policy, p.episodes, p.mean, p.std
        );
    }
    Some(t)
}

fn first_file(dir: &Path, ext: &str) -> Option<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(&format!(".{ext}")))
        .collect();
    names.sort();
    names.into_iter().next()
}

/// The mapper's `report.json` as a small table.
fn map_summary(path: &Path) -> Option<String> {
    let r: slam::scan_run::ScanRunReport =
        serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    let mut md = String::from("| quantity | value |\n|---|---|\n");
    for (label, value) in [
        ("scans", r.scans.to_string()),
        ("trajectory nodes", r.nodes.to_string()),
        ("submaps", r.submaps.to_string()),
        ("loop-closure searches", r.loop_searches.to_string()),
        ("loop-closure constraints", r.loop_constraints.to_string()),
        ("log duration (s)", format!("{:.2}", r.log_duration_s)),
        ("processing time (s)", format!("{:.2}", r.processing_s)),
        ("× real time", format!("{:.2}", r.realtime_factor)),
    ] {
        let _ = writeln!(md, "| {label} | {value} |");
    }
    Some(md)
}
