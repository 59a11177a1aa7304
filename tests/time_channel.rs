//! The time channel is the same whoever builds the map: a simulated survey, written as a
//! CARMEN log with its true poses as odometry and mapped by `ganslam map`, gives the channel
//! the simulator records for the same poses (when each cell was first observed).
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use houseexpo::Plan;
use sim::{SimConfig, Simulator, World, random_actions};

fn ganslam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
}

#[test]
fn mapped_survey_has_the_simulators_time_channel() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = SimConfig::load(&root.join("configs/sim/gan-slam.json"))
        .unwrap()
        .without_errors();
    let plan =
        Plan::load(root.join("houseexpo/samples/3a977bda0c177c31c8c64e8076562d5a.json")).unwrap();
    let world = World::from_plan(&plan, &cfg, 1).unwrap();
    let start = world.sample_free_poses(1, 0.5, 3).unwrap()[0];
    let mut sim = Simulator::new(world, &cfg, 1).unwrap();
    sim.reset_to(start).unwrap();
    for a in random_actions(60, 4) {
        sim.step(a);
    }
    let poses: Vec<ogm::Pose2> = sim
        .trajectory_true()
        .iter()
        .map(|p| ogm::Pose2::new(p.x, p.y, p.yaw))
        .collect();
    let builder = sim.error_free_builder();
    assert_eq!(
        builder.n_scans() as usize,
        poses.len(),
        "one scan per trajectory pose"
    );
    assert!(poses.len() > 40, "{} scans", poses.len());

    // The survey as a CARMEN log (ROBOTLASER1: own start angle and step), no-return beams as
    // Intel's 81.83 m.
    let mut log = String::new();
    for (k, p) in poses.iter().enumerate() {
        let scan = sim.laser_scan(p);
        // The simulator lists beams from left to right; the log, from right to left.
        let n = scan.ranges.len();
        let order: Vec<usize> = (0..n).rev().collect();
        let start = scan.angles[order[0]];
        let step = scan.angles[order[0]] - scan.angles[order[1]];
        let step = -step;
        let ranges: Vec<String> = order
            .iter()
            .map(|&i| {
                if scan.hits[i] {
                    format!("{:.4}", scan.ranges[i])
                } else {
                    "81.83".into()
                }
            })
            .collect();
        let t = 1.0 + 0.2 * k as f64;
        let _ = writeln!(
            log,
            "ROBOTLASER1 0 {start:.9} {:.9} {step:.9} 81.83 0.01 0 {n} {} 0 {:.6} {:.6} {:.6} {:.6} {:.6} {:.6} 0 0 0 0 0 {t:.3} sim {t:.3}",
            step * n as f64,
            ranges.join(" "),
            p.x,
            p.y,
            p.yaw,
            p.x,
            p.y,
            p.yaw
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("survey.log");
    std::fs::write(&log_path, log).unwrap();
    // The Intel preset with every scan a node and free rays as long as the simulated laser.
    let mut mcfg: serde_json::Value =
        serde_json::from_slice(&std::fs::read(root.join("configs/slam/carmen.json")).unwrap())
            .unwrap();
    mcfg["max_free_ray"] = cfg.laser.range_m.into();
    mcfg["motion_filter"] = serde_json::json!({
        "max_time_seconds": 0.0, "max_distance_meters": 0.0, "max_angle_radians": 0.0
    });
    let mcfg_path = dir.path().join("mapper.json");
    std::fs::write(&mcfg_path, mcfg.to_string()).unwrap();
    let out = dir.path().join("map");
    let st = ganslam()
        .arg("map")
        .arg(&log_path)
        .arg("--config")
        .arg(&mcfg_path)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let map = ogm::io::load_map(out.join("map.yaml")).unwrap();
    let mapped =
        ogm::io::load_time_png(&out.join("map.time.png"), map.to_trinary().meta()).unwrap();

    // Cell by cell, through world coordinates (the two grids have their own origins).
    let simulated = builder.first_seen();
    let sm = *simulated.meta();
    let (mut common, mut close) = (0usize, 0usize);
    let sim_seen = simulated.data().iter().filter(|t| !t.is_nan()).count();
    let mm = *mapped.meta();
    let mut exact = 0usize;
    for iy in 0..mm.height {
        for ix in 0..mm.width {
            let t_map = mapped.data()[iy * mm.width + ix];
            if t_map.is_nan() {
                continue;
            }
            let (x, y) = mm.cell_center(ix, iy);
            let (gx, gy) = sm.world_to_grid(x, y);
            let Some(&t_sim) = simulated.get_i(gx.floor() as i64, gy.floor() as i64) else {
                continue;
            };
            if t_sim.is_nan() {
                continue;
            }
            common += 1;
            // In scans of the run, rounded (the PNG's 8-bit step is below one scan here).
            let scans = ((t_map - t_sim).abs() * (poses.len() - 1) as f32).round() as usize;
            exact += (scans == 0) as usize;
            close += (scans <= 3) as usize;
        }
    }
    assert!(
        common as f64 > 0.9 * sim_seen as f64,
        "{common} of the simulator's {sim_seen} observed cells are observed in the map"
    );
    // The mapper matches each scan, so its poses differ from the true ones by millimetres and
    // a cell at the edge of a ray fan may be first seen a scan or two apart (85 % agree
    // exactly, 98.5 % within three scans when this was written).
    assert!(
        exact as f64 > 0.8 * common as f64,
        "{exact} of {common} common cells were first seen in the same scan"
    );
    assert!(
        close as f64 > 0.95 * common as f64,
        "{close} of {common} common cells were first seen within three scans"
    );
}
