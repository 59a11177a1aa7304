//! End-to-end: `ganslam simulate` on a bundled plan with each preset writes every output, and
//! the same seed gives the same bytes.
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn simulate(preset: &str, seed: u64, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
        .current_dir(repo())
        .arg("simulate")
        .arg("houseexpo/samples/1f99717550c31ae321ca2313edceedcc.json")
        .args(["--config", &format!("configs/sim/{preset}.json")])
        .args(["--steps", "120", "--seed", &seed.to_string()])
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run ganslam")
}

const FILES: [&str; 11] = [
    "erroneous.pgm",
    "erroneous.yaml",
    "error_free.pgm",
    "error_free.yaml",
    "clean.pgm",
    "clean.yaml",
    "trajectory_true.csv",
    "trajectory_estimated.csv",
    "errors.json",
    "preview.png",
    "errors.json",
];

#[test]
fn simulate_writes_all_outputs_for_each_preset() {
    let t = tempfile::tempdir().unwrap();
    for preset in ["gan-slam", "pseudoslam-gym", "pseudoslam-demo"] {
        let out = t.path().join(preset);
        let o = simulate(preset, 3, &out, &[]);
        assert!(
            o.status.success(),
            "{preset}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        for f in FILES {
            let p = out.join(f);
            assert!(
                p.exists() && std::fs::metadata(&p).unwrap().len() > 0,
                "{preset}: {f} missing"
            );
        }
        // All three maps share one frame: identical YAML geometry, same PGM size.
        let yaml = |n: &str| std::fs::read_to_string(out.join(n)).unwrap();
        let geometry = |y: String| {
            y.lines()
                .filter(|l| !l.starts_with("image"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(
            geometry(yaml("erroneous.yaml")),
            geometry(yaml("clean.yaml"))
        );
        assert_eq!(
            geometry(yaml("error_free.yaml")),
            geometry(yaml("clean.yaml"))
        );
        let pgm = std::fs::read(out.join("clean.pgm")).unwrap();
        assert_eq!(
            pgm.len(),
            std::fs::read(out.join("erroneous.pgm")).unwrap().len()
        );
        // 120 actions plus the start pose at least; one row per sub-step.
        let rows = std::fs::read_to_string(out.join("trajectory_true.csv"))
            .unwrap()
            .lines()
            .count();
        assert!(rows > 1, "{preset}: {rows} trajectory rows");
        let e: serde_json::Value = serde_json::from_str(&yaml("errors.json")).unwrap();
        assert_eq!(e["steps"], 120);
        assert!(e["coverage"].as_f64().unwrap() > 0.0);
    }
    // Same seed → same bytes.
    let a = t.path().join("again");
    assert!(simulate("gan-slam", 3, &a, &[]).status.success());
    for f in FILES {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(t.path().join("gan-slam").join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn simulate_replays_an_action_file_and_rejects_bad_input() {
    let t = tempfile::tempdir().unwrap();
    let actions = t.path().join("actions.txt");
    std::fs::write(&actions, "FFLFFRFF\nLLFF\n").unwrap();
    let out = t.path().join("file");
    let o = simulate(
        "pseudoslam-gym",
        0,
        &out,
        &["--actions", actions.to_str().unwrap()],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("errors.json")).unwrap()).unwrap();
    assert_eq!(e["steps"], 12);

    std::fs::write(&actions, "FFX").unwrap();
    let o = simulate(
        "pseudoslam-gym",
        0,
        &t.path().join("bad"),
        &["--actions", actions.to_str().unwrap()],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("line 1") && err.contains("'X'"), "{err}");

    let cfg = t.path().join("bad.json");
    let text = std::fs::read_to_string(repo().join("configs/sim/gan-slam.json")).unwrap();
    std::fs::write(&cfg, text.replace("\"fov_deg\": 180", "\"fov_deg\": 720")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_ganslam"))
        .current_dir(repo())
        .args([
            "simulate",
            "houseexpo/samples/1f99717550c31ae321ca2313edceedcc.json",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(t.path().join("never"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("laser.fov_deg"), "{err}");
    assert!(
        !t.path().join("never").exists(),
        "no output on a config error"
    );
}
