//! Paired metrics on crafted maps and `run_eval` on a crafted dataset.
use std::path::Path;

use gan::eval::dataset::{error_types, list_samples};
use gan::eval::report::{Scores, grid_to_gray, score};
use gan::eval::{EvalOptions, FidInception, HashWeights, Subject, run_eval};
use gan::{Cleaner, Generator, InitType, ModelConfig};
use ogm::io::{MapParams, load_image_as_map};
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};
use serde_json::{Value, json};

/// Rows top-down: `#` occupied, `.` free, `?` unknown.
fn grid(rows: &[&str]) -> TrinaryGrid {
    let h = rows.len();
    let w = rows[0].len();
    let meta = GridMeta::new(w, h, 0.05, Pose2::new(0.0, 0.0, 0.0));
    let mut g = Grid::new(meta, Cell::Unknown);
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

const TRUTH: [&str; 8] = [
    "??????????",
    "?########?",
    "?#......#?",
    "?#......#?",
    "?#......#?",
    "?#......#?",
    "?########?",
    "??????????",
];
/// The right half of the room never observed.
const INCOMPLETE: [&str; 8] = [
    "??????????",
    "?########?",
    "?#...???#?",
    "?#...???#?",
    "?#...???#?",
    "?#...???#?",
    "?########?",
    "??????????",
];
/// Two speckles of phantom obstacles.
const SPECKLE: [&str; 8] = [
    "??????????",
    "?########?",
    "?#......#?",
    "?#..#...#?",
    "?#......#?",
    "?#....#.#?",
    "?########?",
    "??????????",
];

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn crafted_maps_score_as_counted() {
    let truth = grid(&TRUTH);
    let s = score(&truth, &truth, &truth, 1.0).unwrap();
    assert_eq!(
        s,
        Scores {
            occupied_iou: 1.0,
            free_iou: 1.0,
            boundary_f1: 1.0,
            accuracy: 1.0,
            wall_f1_1: 1.0,
            wall_f1_2: 1.0,
            wall_precision_2: 1.0,
            wall_recall_2: 1.0,
            false_walls: 0.0,
            leak: 0.0,
            free_recall_hull: 1.0,
        }
    );
    // 12 of 24 free cells seen, walls intact.
    let s = score(&grid(&INCOMPLETE), &grid(&INCOMPLETE), &truth, 1.0).unwrap();
    assert!(close(s.free_iou, 0.5), "{s:?}");
    assert!(close(s.occupied_iou, 1.0), "{s:?}");
    assert!(close(s.accuracy, 36.0 / 48.0), "{s:?}");
    assert!(
        s.boundary_f1 < 1.0,
        "walls beside unknown are no boundary: {s:?}"
    );
    // 24 true walls + 2 phantom ones; 22 of 24 free.
    let s = score(&grid(&SPECKLE), &grid(&SPECKLE), &truth, 1.0).unwrap();
    assert!(close(s.occupied_iou, 24.0 / 26.0), "{s:?}");
    assert!(
        close(s.false_walls, 0.0),
        "phantoms beside true walls are within 2: {s:?}"
    );
    assert!(close(s.free_iou, 22.0 / 24.0), "{s:?}");
    assert!(close(s.accuracy, 46.0 / 48.0), "{s:?}");
    // Size mismatch is an error.
    assert!(score(&grid(&TRUTH[..7]), &truth, &truth, 1.0).is_err());
}

#[test]
fn manifest_errors_map_to_the_papers_types() {
    let e = json!({"range_sigma_m": 0.02, "odom_scale_error": 0.0, "odom_trans_sigma": 0.01,
                   "heading_drift_per_m": 0.0, "jump_prob": 0.0, "glass_fraction": 0.3, "glass_pass_prob": 0.5});
    assert_eq!(
        error_types(&e, Some(0.99)),
        vec!["sensor_noise", "linear_offset", "accidental_observation"]
    );
    assert_eq!(
        error_types(&json!({"jump_prob": 0.1}), Some(0.5)),
        vec!["angular_offset", "incomplete_observation"]
    );
    assert_eq!(error_types(&json!({}), Some(1.0)), vec!["error_free"]);
    // Glass that never transmits is no accidental observation.
    assert_eq!(
        error_types(
            &json!({"glass_fraction": 0.3, "glass_pass_prob": 0.0}),
            None
        ),
        vec!["error_free"]
    );
}

fn write_png(path: &Path, g: &TrinaryGrid) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let img =
        image::GrayImage::from_raw(g.width() as u32, g.height() as u32, grid_to_gray(g)).unwrap();
    img.save(path).unwrap();
}

/// testA: identical, incomplete, speckled (+ one train sample that must be ignored).
fn crafted_dataset(dir: &Path) {
    let truth = grid(&TRUTH);
    let zero = json!({"range_sigma_m": 0.0});
    let cases = [
        ("s0", grid(&TRUTH), "test", 0.0, 1.0, zero.clone()),
        ("s1", grid(&INCOMPLETE), "test", 1.0, 0.5, zero.clone()),
        (
            "s2",
            grid(&SPECKLE),
            "test",
            1.0,
            1.0,
            json!({"range_sigma_m": 0.02}),
        ),
        ("t0", grid(&SPECKLE), "train", 1.0, 1.0, zero),
    ];
    let mut manifest = String::new();
    for (name, a, split, sev, cov, errors) in cases {
        let file = format!("{name}.png");
        write_png(&dir.join(format!("{split}A/{file}")), &a);
        write_png(&dir.join(format!("{split}B/{file}")), &truth);
        write_png(&dir.join(format!("pairedB/{file}")), &truth);
        let line = json!({"name": file, "split": split, "policy": "frontier", "severity": sev,
            "coverage": cov, "errors": errors, "map": {"resolution_m": 0.05},
            "files": {"a": format!("{split}A/{file}"), "b": format!("{split}B/{file}"), "paired_b": format!("pairedB/{file}")}});
        manifest += &format!("{line}\n");
    }
    std::fs::write(dir.join("manifest.jsonl"), manifest).unwrap();
}

#[test]
fn baseline_report_on_a_crafted_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    crafted_dataset(&data);
    let samples = list_samples(&data, "test").unwrap();
    assert_eq!(
        samples.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
        ["s0", "s1", "s2"]
    );
    let out = tmp.path().join("report");
    let opts = EvalOptions {
        data: data.clone(),
        n: 10,
        grid_samples: 2,
        ..EvalOptions::default()
    };
    let net = FidInception::load(&HashWeights::new(0), &gan::default_device()).unwrap();
    let mut stages = Vec::new();
    let r = run_eval(
        &opts,
        &Subject::Baseline,
        Some(&net),
        &out,
        &mut |s, d, t| {
            if d == t {
                stages.push(s.to_string())
            }
        },
    )
    .unwrap();
    assert_eq!(stages, ["samples", "reference"]);
    assert_eq!((r.n, r.n_available), (3, 3));
    let o = &r.overall;
    assert!(
        close(o.input.occupied_iou, (2.0 + 24.0 / 26.0) / 3.0),
        "{o:?}"
    );
    assert!(
        close(o.input.free_iou, (1.0 + 0.5 + 22.0 / 24.0) / 3.0),
        "{o:?}"
    );
    assert_eq!(o.input, o.output);
    assert_eq!(o.delta.occupied_iou, 0.0);
    let inc = &r.by_error_type["incomplete_observation"];
    assert_eq!(inc.n, 1);
    assert!(close(inc.input.free_iou, 0.5));
    assert_eq!(r.by_error_type["sensor_noise"].n, 1);
    assert_eq!(r.by_error_type["error_free"].n, 1);
    assert_eq!(r.by_severity["1.00"].n, 2);
    assert_eq!(r.by_policy["frontier"].n, 3);
    let d = r.distribution.as_ref().unwrap();
    assert_eq!(d.metric, "fd_random_inception");
    assert_eq!(d.n_reference, 3);
    assert!(d.input.is_finite() && d.input > 0.0, "{d:?}");
    assert_eq!(d.input, d.output);
    // Worst grid starts with the speckled map (lowest occupied IoU).
    assert_eq!(r.grids["grid_worst.png"][0], "s2");
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["samples"].as_array().unwrap().len(), 3);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| all | 3 |") && md.contains("fd_random_inception"),
        "{md}"
    );
    // Error types and severities differ between samples; the policy does not.
    assert!(
        md.contains("### By error type") && md.contains("### By severity"),
        "{md}"
    );
    assert!(
        !md.contains("### By policy")
            && md.contains("Every sample has the policy frontier (its row"),
        "{md}"
    );
    let grid = image::open(out.join("grid_worst.png")).unwrap();
    assert_eq!((grid.width(), grid.height()), (3 * 160 + 16, 2 * 160 + 12));
}

#[test]
fn model_outputs_are_written_and_scored() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    crafted_dataset(&data);
    let dev = gan::default_device();
    let cfg = ModelConfig {
        ngf: 4,
        n_blocks: 1,
        ndf: 4,
        size: 16,
        netf_nc: 8,
        ..ModelConfig::default()
    };
    dev.seed(5);
    let g = Generator::new(&cfg, InitType::Normal, 0.02, &dev);
    let cleaner = Cleaner::from_generator(g, cfg, &dev);
    let subject = Subject::Model {
        cleaner: &cleaner,
        options: Default::default(),
        name: "tiny random generator".into(),
        use_time: true,
    };
    let opts = EvalOptions {
        data: data.clone(),
        n: 2,
        ..EvalOptions::default()
    };
    let out = tmp.path().join("r1");
    let r = run_eval(&opts, &subject, None, &out, &mut |_, _, _| {}).unwrap();
    assert_eq!(r.n, 2);
    assert!(r.distribution.is_none());
    for s in &r.samples {
        let written = load_image_as_map(
            out.join(format!("outputs/{}.png", s.name)),
            &MapParams::new(0.05),
        )
        .unwrap()
        .to_trinary();
        let truth = grid(&TRUTH);
        let input = load_image_as_map(
            data.join(format!("testA/{}.png", s.name)),
            &MapParams::new(0.05),
        )
        .unwrap()
        .to_trinary();
        assert_eq!(score(&written, &input, &truth, 1.0).unwrap(), s.output);
        for v in [
            s.output.occupied_iou,
            s.output.free_iou,
            s.output.boundary_f1,
        ] {
            assert!((0.0..=1.0).contains(&v));
        }
    }
    // Same inputs, same seed: the same report.
    let out2 = tmp.path().join("r2");
    let r2 = run_eval(&opts, &subject, None, &out2, &mut |_, _, _| {}).unwrap();
    assert_eq!(
        std::fs::read(out.join("report.json")).unwrap(),
        std::fs::read(out2.join("report.json")).unwrap()
    );
    assert_eq!(r.overall, r2.overall);
}

#[test]
fn bad_datasets_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let e = list_samples(tmp.path(), "test").unwrap_err().to_string();
    assert!(e.contains("testA"), "{e}");
    assert!(
        list_samples(tmp.path(), "val")
            .unwrap_err()
            .to_string()
            .contains("`val`")
    );
    std::fs::write(
        tmp.path().join("manifest.jsonl"),
        "{\"name\": \"x\", \"split\": \"test\"}\nnot json\n",
    )
    .unwrap();
    let e = list_samples(tmp.path(), "test").unwrap_err().to_string();
    assert!(e.contains("manifest.jsonl") && e.contains("line 2"), "{e}");
}
