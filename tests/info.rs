//! `ganslam info` end to end: a rendered plan's YAML is described with the counts and geometry
//! the rasterizer produced; a YAML pointing to a missing image fails naming both files.
use std::process::Command;

use houseexpo::{Plan, RasterOptions, rasterize};

const BIN: &str = env!("CARGO_BIN_EXE_ganslam");
const PLAN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/houseexpo/samples/1f99717550c31ae321ca2313edceedcc.json"
);

#[test]
fn info_reports_the_rendered_counts_and_geometry() {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args(["render", PLAN, "--resolution", "0.05", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let yaml = out.path().join("1f99717550c31ae321ca2313edceedcc.yaml");
    let o = Command::new(BIN)
        .arg("info")
        .arg(&yaml)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();

    let plan = Plan::load(PLAN).unwrap();
    let want = rasterize(
        &plan,
        &RasterOptions {
            resolution: 0.05,
            ..RasterOptions::default()
        },
    )
    .unwrap();
    let (unknown, free, occupied) = want.counts();
    assert_eq!(v["width"], want.width());
    assert_eq!(v["height"], want.height());
    assert_eq!(v["resolution"], 0.05);
    assert_eq!(v["mode"], "trinary");
    assert_eq!(v["cells"]["unknown"], unknown);
    assert_eq!(v["cells"]["free"], free);
    assert_eq!(v["cells"]["occupied"], occupied);
    let origin = want.meta().origin;
    assert!((v["origin"][0].as_f64().unwrap() - origin.x).abs() < 1e-9);
    assert!((v["origin"][1].as_f64().unwrap() - origin.y).abs() < 1e-9);
}

#[test]
fn info_names_a_missing_image() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("map.yaml");
    std::fs::write(
        &yaml,
        "image: gone.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
    )
    .unwrap();
    let o = Command::new(BIN).arg("info").arg(&yaml).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("gone.pgm") && err.contains("map.yaml"),
        "{err}"
    );
}
