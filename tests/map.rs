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
        .arg("150")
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
    // The mapper must beat the noisy odometry it was given (carmen.json's noise model, seed 7).
    let log = slam::read_log(
        &root.join("slam/data/intel_head150.gfs.log"),
        &slam::ReadOptions::default(),
    )
    .unwrap();
    let truth: Vec<_> = log.scans.iter().take(150).map(|s| s.odom).collect();
    let cfg = slam::MapperConfig::load(&root.join("configs/slam/carmen.json")).unwrap();
    let noisy = cfg.odometry_noise.perturb(&truth);
    let stamps = log.scans.iter().map(|s| s.timestamp);
    let odom = slam::Trajectory::new(stamps.clone().zip(noisy).collect());
    let reference = slam::Trajectory::new(stamps.zip(truth).collect());
    let odom_rmse = slam::metrics::ate(&odom, &reference, 1e-6).unwrap().rmse;
    eprintln!("ATE mapper {rmse} m, noisy odometry {odom_rmse} m");
    assert!(rmse < odom_rmse, "ATE {rmse} m vs odometry {odom_rmse} m");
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
