//! End-to-end: `ganslam map` on the bundled Intel piece writes a map that loads back, and
//! `ganslam eval-slam` scores trajectories.
use std::path::Path;
use std::process::Command;

fn ganslam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
}

#[test]
fn map_bundled_intel_piece_and_load_the_result() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("map");
    let st = ganslam()
        .arg("map")
        .arg(root.join("slam/data/intel_head150.gfs.log"))
        .arg("--config")
        .arg(root.join("configs/slam/carmen.json"))
        .arg("--out")
        .arg(&out)
        .arg("--add-odometry-noise")
        .arg("--limit")
        .arg("80")
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    for f in [
        "map.yaml",
        "map.pgm",
        "map.png",
        "trajectory.csv",
        "trajectory.tum",
        "report.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let info = ganslam()
        .arg("info")
        .arg(out.join("map.yaml"))
        .output()
        .unwrap();
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let map = ogm::io::load_map(out.join("map.yaml")).unwrap();
    let (unknown, free, occupied) = map.counts();
    assert!(
        free > 20 * occupied / 10 && occupied > 1000,
        "{unknown} {free} {occupied}"
    );
    // The trajectory has one pose per accepted scan and scores against the log's own poses.
    let st = ganslam()
        .args(["eval-slam", "--json", "--trajectory"])
        .arg(out.join("trajectory.tum"))
        .arg("--reference")
        .arg(root.join("slam/data/intel_head150.gfs.log"))
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&st.stdout).unwrap();
    let rmse = v["ate"]["rmse"].as_f64().unwrap();
    assert!(v["ate"]["pairs"].as_u64().unwrap() >= 70);
    assert!(rmse < 0.5, "ATE {rmse} m against the corrected poses");
}

#[test]
fn bad_inputs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("bad.log");
    std::fs::write(&log, "ODOM 0 0 0 0 0 0 1 h 1\nFLASER 3 1 2\n").unwrap();
    let st = ganslam()
        .arg("map")
        .arg(&log)
        .arg("--out")
        .arg(dir.path().join("o"))
        .arg("--config")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/slam/carmen.json"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("bad.log:2:"), "{err}");
    let st = ganslam()
        .args(["eval-slam", "--trajectory"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(!st.status.success());
}
