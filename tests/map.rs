//! End-to-end: `ganslam map` on the bundled Intel piece writes a map that loads back, and
//! `ganslam eval-slam` scores trajectories.
use std::path::Path;
use std::process::Command;

fn ganslam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
}

/// Run `cmd` and fail the test with its stderr unless it succeeds.
fn succeeds(cmd: &mut Command) {
    let st = cmd.output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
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
        .arg("--vector")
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
    // The typed report (what the demo reads) of 150 scans with the noise preset.
    let report: slam::scan_run::ScanRunReport =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report.scans, 150);
    assert!(report.nodes > 0 && report.nodes <= 150, "{report:?}");
    assert!(report.odometry_noise.is_some() && report.recording.is_none());
    assert!(report.log_duration_s > 0.0 && report.realtime_factor > 0.0);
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
    // --vector: the map's vector plan, walls as LineStrings in metres inside the map's extent.
    let geo: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("vector/plan.geojson")).unwrap()).unwrap();
    let walls: Vec<&serde_json::Value> = geo["features"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["geometry"]["type"] == "LineString")
        .collect();
    assert!(walls.len() > 10, "{} walls", walls.len());
    let m = map.meta;
    let (x0, y0) = (m.origin.x, m.origin.y);
    let (x1, y1) = (
        x0 + m.width as f64 * m.resolution,
        y0 + m.height as f64 * m.resolution,
    );
    for w in &walls {
        for p in w["geometry"]["coordinates"].as_array().unwrap() {
            let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(x >= x0 - 0.1 && x <= x1 + 0.1 && y >= y0 - 0.1 && y <= y1 + 0.1);
        }
    }
    let dxf = std::fs::read_to_string(out.join("vector/plan.dxf")).unwrap();
    assert!(dxf.contains("WALLS"));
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

/// `simulate-3d` writes a cloud folder with its truth; `map` reads it through the 3-D front end
/// and scores itself against that truth (`--reference`, `--truth`).
#[test]
fn simulated_vlp16_survey_maps_and_scores_against_the_plan() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    // The bundled preset with a coarser azimuth and a shorter drive, to stay fast in tests.
    let mut cfg: serde_json::Value = serde_json::from_slice(
        &std::fs::read(root.join("configs/sim3d/vlp16-survey.json")).unwrap(),
    )
    .unwrap();
    cfg["sim"] = root
        .join("configs/sim/gan-slam.json")
        .display()
        .to_string()
        .into();
    cfg["steps"] = 40.into();
    cfg["sensor"]["azimuth_step_deg"] = 0.8.into();
    let cfg_path = dir.path().join("survey.json");
    std::fs::write(&cfg_path, cfg.to_string()).unwrap();
    let survey = dir.path().join("clouds");
    let st = ganslam()
        .arg("simulate-3d")
        .arg(root.join("houseexpo/samples/3a977bda0c177c31c8c64e8076562d5a.json"))
        .arg("--config")
        .arg(&cfg_path)
        .args(["--seed", "5", "--out"])
        .arg(&survey)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let n_bin = std::fs::read_dir(&survey)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "bin")
        })
        .count();
    assert!(n_bin >= 40, "{n_bin} clouds");
    for f in [
        "times.txt",
        "poses_true.tum",
        "truth.yaml",
        "truth.pgm",
        "truth.png",
        "survey.json",
    ] {
        assert!(survey.join(f).is_file(), "{f} missing");
    }
    assert!(!dir.path().join("clouds.tmp").exists());

    let out = dir.path().join("map3d");
    let st = ganslam()
        .arg("map")
        .arg(&survey)
        .arg("--config")
        .arg(root.join("configs/slam/vlp16.json"))
        .arg("--out")
        .arg(&out)
        .arg("--reference")
        .arg(survey.join("poses_true.tum"))
        .arg("--truth")
        .arg(survey.join("truth.yaml"))
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(out.join("map_on_truth.png").is_file());
    let gt = &report["ground_truth"];
    let ate = gt["ate"]["rmse"].as_f64().unwrap();
    let pairs = gt["ate"]["pairs"].as_u64().unwrap() as usize;
    assert!(pairs > n_bin / 2 && pairs <= n_bin, "{pairs} of {n_bin}");
    assert!(ate < 0.05, "ATE {ate} m");
    let raw = &gt["truth"]["raw"];
    let (free, wall) = (
        raw["free_iou"].as_f64().unwrap(),
        raw["wall_f1"].as_f64().unwrap(),
    );
    eprintln!("survey: {n_bin} clouds, ATE {ate:.4} m, free IoU {free:.3}, wall F1 {wall:.3}");
    // The drive sees only part of the plan, but what it maps lies on the plan.
    assert!(free > 0.3 && wall > 0.3, "{raw}");
    // A missing truth file is refused before anything is mapped.
    let st = ganslam()
        .arg("map")
        .arg(&survey)
        .arg("--out")
        .arg(dir.path().join("other"))
        .arg("--reference")
        .arg(survey.join("poses_true.tum"))
        .arg("--truth")
        .arg(dir.path().join("nope.yaml"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("nope.yaml"));
    assert!(!dir.path().join("other").exists());

    // The same clouds as sensor_msgs/PointCloud2 in a ROS 2 MCAP map to the same map.
    let bag = dir.path().join("survey.mcap");
    write_cloud_mcap(&survey, &bag);
    let out_bag = dir.path().join("map_bag");
    let config = root.join("configs/slam/vlp16.json");
    succeeds(
        ganslam()
            .arg("map")
            .arg(&bag)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(&out_bag),
    );
    let a = ogm::io::load_map(out.join("map.yaml")).unwrap();
    let b = ogm::io::load_map(out_bag.join("map.yaml")).unwrap();
    assert_eq!(a.meta.width, b.meta.width);
    let same = a
        .occupancy
        .data()
        .iter()
        .zip(b.occupancy.data())
        .filter(|(x, y)| x == y)
        .count();
    assert!(
        same as f64 >= 0.999 * a.occupancy.data().len() as f64,
        "{same} of {} cells agree",
        a.occupancy.data().len()
    );
}

/// The KITTI clouds of `dir` (stamps from its times.txt) as a ROS 2 MCAP of
/// sensor_msgs/PointCloud2 on /velodyne_points: x, y, z, intensity as FLOAT32, CDR.
fn write_cloud_mcap(dir: &Path, bag: &Path) {
    let times: Vec<f64> = std::fs::read_to_string(dir.join("times.txt"))
        .unwrap()
        .lines()
        .map(|l| l.trim().parse().unwrap())
        .collect();
    let mut bins: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bin"))
        .collect();
    bins.sort();
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(std::io::BufWriter::new(std::fs::File::create(bag).unwrap()))
        .unwrap();
    let schema = w
        .add_schema("sensor_msgs/msg/PointCloud2", "ros2msg", b"")
        .unwrap();
    let ch = w
        .add_channel(schema, "/velodyne_points", "cdr", &Default::default())
        .unwrap();
    for (i, (bin, &t)) in bins.iter().zip(&times).enumerate() {
        let data = std::fs::read(bin).unwrap();
        let mut b = vec![0u8, 1, 0, 0];
        let put = |b: &mut Vec<u8>, v: u32| {
            while !(b.len() - 4).is_multiple_of(4) {
                b.push(0);
            }
            b.extend_from_slice(&v.to_le_bytes());
        };
        let string = |b: &mut Vec<u8>, s: &str| {
            put(b, s.len() as u32 + 1);
            b.extend_from_slice(s.as_bytes());
            b.push(0);
        };
        let sec = t.floor();
        put(&mut b, sec as u32);
        put(&mut b, ((t - sec) * 1e9).round() as u32);
        string(&mut b, "velodyne");
        put(&mut b, 1);
        put(&mut b, (data.len() / 16) as u32);
        put(&mut b, 4);
        for (k, name) in ["x", "y", "z", "intensity"].iter().enumerate() {
            string(&mut b, name);
            put(&mut b, 4 * k as u32);
            b.push(7);
            put(&mut b, 1);
        }
        b.push(0);
        put(&mut b, 16);
        put(&mut b, data.len() as u32);
        put(&mut b, data.len() as u32);
        b.extend_from_slice(&data);
        b.push(1);
        let ns = (t * 1e9).round() as u64;
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: ns,
            publish_time: ns,
        };
        w.write_to_known_channel(&header, &b).unwrap();
    }
    w.finish().unwrap();
}
