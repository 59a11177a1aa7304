//! `ganslam eval` end to end on a crafted paired dataset.
use std::path::Path;
use std::process::Command;

use gan::eval::report::save_png;
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};
use serde_json::{Value, json};

fn grid(rows: &[&str]) -> TrinaryGrid {
    let (w, h) = (rows[0].len(), rows.len());
    let mut g = Grid::new(
        GridMeta::new(w, h, 0.05, Pose2::new(0.0, 0.0, 0.0)),
        Cell::Unknown,
    );
    for (r, line) in rows.iter().enumerate() {
        for (x, ch) in line.chars().enumerate() {
            let c = match ch {
                '#' => Cell::Occupied,
                '.' => Cell::Free,
                _ => Cell::Unknown,
            };
            g.set(x, h - 1 - r, c);
        }
    }
    g
}

const TRUTH: [&str; 6] = [
    "????????", "?######?", "?#....#?", "?#....#?", "?######?", "????????",
];
const HALF: [&str; 6] = [
    "????????", "?######?", "?#..??#?", "?#..??#?", "?######?", "????????",
];

/// s0 = truth, s1 = right half unobserved (free IoU 4/8 = 0.5).
fn dataset(dir: &Path) {
    let mut manifest = String::new();
    for (name, a, cov) in [("s0", &TRUTH, 1.0), ("s1", &HALF, 0.5)] {
        let file = format!("{name}.png");
        save_png(&dir.join("testA").join(&file), &grid(a)).unwrap();
        save_png(&dir.join("testB").join(&file), &grid(&TRUTH)).unwrap();
        save_png(&dir.join("pairedB").join(&file), &grid(&TRUTH)).unwrap();
        let line = json!({"name": file, "split": "test", "policy": "frontier", "severity": 1.0,
                          "coverage": cov, "errors": {"range_sigma_m": 0.01}});
        manifest += &format!("{line}\n");
    }
    std::fs::write(dir.join("manifest.jsonl"), manifest).unwrap();
}

fn ganslam(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
        .args(args)
        .output()
        .expect("run ganslam")
}

#[test]
fn baseline_eval_writes_the_report() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    let out = tmp.path().join("report");
    let (d, o) = (data.to_str().unwrap(), out.to_str().unwrap());
    let r = ganslam(&["eval", "--baseline", "--data", d, "--out", o, "--n", "10"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("fd_random_inception"), "{stdout}");
    let rep: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(rep["n"], 2);
    assert_eq!(rep["baseline"], true);
    assert_eq!(rep["distribution"]["metric"], "fd_random_inception");
    let free = rep["overall"]["input"]["free_iou"].as_f64().unwrap();
    assert!((free - 0.75).abs() < 1e-12, "{free}");
    assert_eq!(rep["by_error_type"]["incomplete_observation"]["n"], 1);
    for f in ["report.md", "grid_random.png", "grid_worst.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
}

#[test]
fn bad_arguments_fail_with_a_message() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(&data);
    let (d, o) = (
        data.to_str().unwrap(),
        tmp.path().join("r").display().to_string(),
    );
    // --model is required without --baseline.
    let r = ganslam(&["eval", "--data", d, "--out", &o]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--model"));
    // A missing generator names its file.
    let r = ganslam(&[
        "eval",
        "--model",
        "/nonexistent/generator.bpk",
        "--data",
        d,
        "--out",
        &o,
        "--no-fid",
    ]);
    assert!(!r.status.success());
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("/nonexistent/generator"),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    // Not a pytorch-fid checkpoint.
    let png = data.join("testA/s0.png");
    let r = ganslam(&[
        "eval",
        "--baseline",
        "--data",
        d,
        "--out",
        &o,
        "--inception",
        png.to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("s0.png"));
    // Empty split.
    let r = ganslam(&[
        "eval",
        "--baseline",
        "--data",
        d,
        "--out",
        &o,
        "--split",
        "train",
        "--no-fid",
    ]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("no train samples"));
}
