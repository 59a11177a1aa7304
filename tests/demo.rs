//! `ganslam demo` end to end on the bundled data: every stage succeeds, and the report links
//! pictures and tables that exist.
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_ganslam");

#[test]
fn demo_runs_every_stage_and_writes_the_report() {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["demo", "--limit", "4", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");

    let report = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    for stage in [
        "render",
        "simulate",
        "generate",
        "train",
        "eval",
        "scorecard",
        "map",
        "eval-agent",
        "simulate-3d",
        "map-3d",
    ] {
        let row = report
            .lines()
            .find(|l| l.starts_with(&format!("| {stage} |")))
            .unwrap_or_else(|| panic!("no row for {stage}:\n{report}"));
        assert!(row.ends_with("| ok |"), "{row}");
    }
    // Every picture the report shows is there.
    let mut pictures = 0;
    for part in report.split("](").skip(1) {
        let link = &part[..part.find(')').unwrap()];
        if link.ends_with(".png") {
            assert!(out.path().join(link).is_file(), "missing {link}");
            pictures += 1;
        }
    }
    assert!(pictures >= 10, "{pictures} pictures in\n{report}");
    assert!(report.contains("fd_random_inception"), "{report}");
    // The short training run (300 iterations, or fewer when the schedule of 8 epochs of the
    // demo's few pairs ends first) logged its losses, and the warm-up's paired loss fell.
    let log = std::fs::read_to_string(out.path().join("train/losses.jsonl")).unwrap();
    let paired: Vec<f64> = log
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["paired"]
                .as_f64()
                .unwrap()
        })
        .collect();
    let n = paired.len();
    assert!((10..=30).contains(&n), "{n} lines, one per 10 iterations");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!(
        mean(&paired[n - 5..]) < mean(&paired[..5]),
        "paired loss {paired:?}"
    );
    assert!(report.contains("× real time"), "{report}");
    // The scorecard stage scored every error set on windows of the held-out plans; the
    // accidental set's leak is cut (the leak cut removes rays seen through glass).
    let sets: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("scorecard/cleaning.json")).unwrap())
            .unwrap();
    let sets = sets.as_array().unwrap();
    assert_eq!(sets.len(), 8, "{sets:?}");
    for s in sets {
        assert!(s["summary"]["n"].as_u64().unwrap() >= 12, "{s}");
    }
    let accidental = sets.iter().find(|s| s["set"] == "accidental").unwrap();
    let leak = |side: &str| accidental["summary"][side]["leak"].as_f64().unwrap();
    assert!(leak("output") < leak("input"), "{accidental}");
    assert!(report.contains("gap closed on its own score"), "{report}");
    // The exploration table scores all three policies on every bundled plan.
    let explore: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("explore.json")).unwrap()).unwrap();
    let scores = explore.as_array().unwrap();
    assert_eq!(scores.len(), 3);
    for s in scores {
        assert_eq!(s["episodes"], 10, "{s}");
        let m = s["mean"].as_f64().unwrap();
        assert!(m > 0.05 && m <= 1.0, "{s}");
    }
    assert!(
        report.contains("| learned:models/ppo-small/policy.bpk |"),
        "{report}"
    );
    // The 3-D survey's map is scored against its truth, and lies on the plan.
    let map3d: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("map3d/report.json")).unwrap())
            .unwrap();
    let gt = &map3d["ground_truth"];
    assert!(gt["ate"]["rmse"].as_f64().unwrap() < 0.05, "{gt}");
    assert!(
        gt["truth"]["raw"]["wall_f1"].as_f64().unwrap() > 0.5,
        "{gt}"
    );
    assert!(
        gt["truth"]["clean"]["free_iou"].as_f64().unwrap() > 0.5,
        "{gt}"
    );
    assert!(report.contains("ATE after SE(2) alignment"), "{report}");
    // The cleaned map is a map_server map holding only trinary values.
    let clean = ogm::io::load_map(out.path().join("map/map_clean.yaml")).unwrap();
    let (_, free, occupied) = clean.to_trinary().counts();
    assert!(free > 0 && occupied > 0);
}
