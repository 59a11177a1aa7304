//! End-to-end: `ganslam generate` on the bundled sample plans.
use std::path::Path;
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn generate_cli_writes_a_resumable_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let sim = repo().join("configs/sim/gan-slam.json");
    let cfg = format!(
        r#"{{"seed": 5, "sim": {sim:?}, "augment": {{"size": 64}},
            "agents": [{{"policy": "frontier", "steps": 20, "severity": 1}},
                       {{"policy": "random", "steps": 10, "severity": 0.5}}]}}"#,
        sim = sim.display().to_string()
    );
    let cfg_path = tmp.path().join("gen.json");
    std::fs::write(&cfg_path, cfg).unwrap();
    let out = tmp.path().join("ds");
    let run = || {
        Command::new(env!("CARGO_BIN_EXE_ganslam"))
            .args(["generate", "--plans"])
            .arg(repo().join("houseexpo/samples"))
            .arg("--config")
            .arg(&cfg_path)
            .arg("--out")
            .arg(&out)
            .args(["--limit", "2", "--workers", "2", "--sheet"])
            .arg(tmp.path().join("sheet.png"))
            .output()
            .unwrap()
    };
    let o = run();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("4 pairs in the dataset"), "{err}");
    let manifest = std::fs::read_to_string(out.join("manifest.jsonl")).unwrap();
    assert_eq!(manifest.lines().count(), 4);
    for l in manifest.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        for k in ["a", "b", "paired_b"] {
            assert!(out.join(v["files"][k].as_str().unwrap()).is_file());
        }
    }
    assert!(tmp.path().join("sheet.png").is_file());
    // Re-running finds everything done.
    let o = run();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && err.contains("0 made") && err.contains("4 already there"),
        "{err}"
    );

    let bad = Command::new(env!("CARGO_BIN_EXE_ganslam"))
        .args(["generate", "--plans", "houseexpo/samples", "--out"])
        .arg(tmp.path().join("x"))
        .args(["--split", "val"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("expected train, test or all"));
}
