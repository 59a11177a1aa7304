//! End to end: a synthetic VLP-16 driven through an extruded plan; DLO odometry ATE against the
//! ground truth and the 2-D map (cloud → LaserScan → log-odds grid) against the plan raster.

use nalgebra::Isometry3;
use ogm::{GridMeta, LogOddsGrid, LogOddsParams, Pose2};
use sim::vlp16::{Aabb, Vlp16Config, World3, simulate, waypoint_trajectory};
use slam::lidar3d::odometry::S2sGuess;
use slam::lidar3d::scan2d::{ScanParams, cloud_to_scan, level_rotation, project_pose};
use slam::lidar3d::{Odometry, OdometryConfig};

/// An L-shaped flat (12 × 10 m) with 2.7 m walls and four boxes.
fn world() -> World3 {
    let poly = [
        [0.0, 0.0],
        [12.0, 0.0],
        [12.0, 5.0],
        [7.0, 5.0],
        [7.0, 10.0],
        [0.0, 10.0],
    ];
    let boxes = vec![
        Aabb {
            min: [3.0, 0.0, 0.0],
            max: [4.0, 0.6, 1.0],
        },
        Aabb {
            min: [10.5, 3.8, 0.0],
            max: [12.0, 5.0, 2.0],
        },
        Aabb {
            min: [0.0, 6.0, 0.0],
            max: [0.8, 7.5, 1.8],
        },
        Aabb {
            min: [5.5, 8.5, 0.0],
            max: [7.0, 10.0, 0.8],
        },
    ];
    World3::from_polygon(&poly, 2.7, boxes).unwrap()
}

struct Run {
    truth: Vec<Isometry3<f64>>,
    est: Vec<Isometry3<f64>>,
    clouds: Vec<Vec<[f32; 3]>>,
}

fn run() -> Run {
    run_with(OdometryConfig::default())
}

fn run_with(ocfg: OdometryConfig) -> Run {
    let w = world();
    let wp = [[2.0, 2.0], [9.5, 2.0], [9.5, 3.2], [4.5, 3.2], [4.5, 8.0]];
    // Gentle roll/pitch wobble (±1°) so the full 6-DoF problem is exercised.
    let truth = waypoint_trajectory(&wp, 0.8, 0.5, 0.35, 1f64.to_radians(), 11);
    // Decimated azimuth (0.8° instead of 0.2°) keeps the test fast: 450 × 16 beams per scan.
    let cfg = Vlp16Config {
        azimuth_step_deg: 0.8,
        range_sigma: 0.01,
        seed: 5,
        ..Default::default()
    };
    let clouds = simulate(&w, &truth, &cfg).unwrap();
    let mut odo = Odometry::new(ocfg);
    let first = truth[0];
    let mut est = Vec::new();
    for c in &clouds {
        let s = odo.process(c).unwrap();
        assert!(s.registered);
        // The odometry starts at identity; express it in the world frame of the first pose.
        est.push(first * s.world_from_sensor);
    }
    Run { truth, est, clouds }
}

/// Both S2S guesses on the same sweeps. The constant-velocity one (previous pose⁻¹ · pose,
/// composed every scan) used to diverge after ≈ 36 scans: the guess's quaternion norm error grew
/// ×(1 + √2) per scan from rounding, until the non-unit rotation shrank the cloud by centimetres.
/// Same bound for both, and for S2M straight from the constant-velocity guess (S2S skipped);
/// every pose stays a rotation.
#[test]
fn vlp16_both_s2s_guesses_stay_accurate() {
    for (guess, scan_to_scan) in [
        (S2sGuess::Identity, true),
        (S2sGuess::ConstantVelocity, true),
        (S2sGuess::ConstantVelocity, false),
    ] {
        let r = run_with(OdometryConfig {
            s2s_guess: guess,
            scan_to_scan,
            ..OdometryConfig::default()
        });
        let n = r.truth.len();
        assert!(n > 40, "{n} scans: too few for the old divergence to show");
        let mut se = 0.0;
        let mut q_err: f64 = 0.0;
        for (t, e) in r.truth.iter().zip(&r.est) {
            se += (t.translation.vector - e.translation.vector).norm_squared();
            q_err = q_err.max((e.rotation.quaternion().norm() - 1.0).abs());
        }
        let ate = (se / n as f64).sqrt();
        eprintln!(
            "VLP-16 synthetic, {guess:?} guess, S2S {scan_to_scan}: {n} scans, ATE {ate:.5} m, max ||q| - 1| {q_err:.1e}"
        );
        assert!(ate < 0.05, "{guess:?}, S2S {scan_to_scan}: ATE {ate}");
        assert!(
            q_err < 1e-12,
            "{guess:?}, S2S {scan_to_scan}: max ||q| - 1| = {q_err}"
        );
    }
}

#[test]
fn vlp16_odometry_ate_and_map_iou() {
    let r = run();
    let n = r.truth.len();
    assert!((30..=60).contains(&n), "{n} scans");
    let mut se = 0.0;
    let mut worst: f64 = 0.0;
    for (t, e) in r.truth.iter().zip(&r.est) {
        let d = (t.translation.vector - e.translation.vector).norm();
        se += d * d;
        worst = worst.max(d);
    }
    let ate = (se / n as f64).sqrt();
    let rot_end = (r.truth[n - 1].rotation.inverse() * r.est[n - 1].rotation).angle();
    eprintln!(
        "VLP-16 synthetic: {n} scans, ATE {ate:.4} m, worst {worst:.4} m, final rotation error {:.3}°",
        rot_end.to_degrees()
    );
    // Stated bound (the README): translation ATE under 5 cm over this ~20 m run.
    assert!(ate < 0.05, "ATE {ate}");
    assert!(
        rot_end < 1f64.to_radians(),
        "final rotation error {rot_end}"
    );

    // 2-D map from the estimated poses, compared with the plan raster at 5 cm.
    let res = 0.05;
    let meta = GridMeta::new(260, 220, res, Pose2::new(-0.5, -0.5, 0.0));
    let mut grid = LogOddsGrid::new(meta, LogOddsParams::default());
    let sp = ScanParams {
        z_min: -0.3,
        z_max: 0.5,
        range_min: 0.5,
        range_max: 30.0,
        bins: 720,
    };
    for (c, e) in r.clouds.iter().zip(&r.est) {
        let scan = cloud_to_scan(c, &level_rotation(e), &sp);
        scan.insert_into(&mut grid, &project_pose(e), 0.0);
    }
    let probs = grid.probabilities();
    let w = world();
    // Ground truth free space at scan height: inside the plan, outside boxes taller than the band.
    let (mut inter, mut uni, mut occ_ok, mut occ_n) = (0usize, 0usize, 0usize, 0usize);
    for iy in 0..meta.height {
        for ix in 0..meta.width {
            let (x, y) = meta.cell_center(ix, iy);
            let in_box = w
                .boxes
                .iter()
                .any(|b| x >= b.min[0] && x <= b.max[0] && y >= b.min[1] && y <= b.max[1]);
            let gt_free = w.inside(x, y) && !in_box;
            let p = probs.get(ix, iy).copied().unwrap_or(f32::NAN);
            let est_free = p.is_finite() && p < 0.4;
            if gt_free && est_free {
                inter += 1;
            }
            if gt_free || est_free {
                uni += 1;
            }
            if p.is_finite() && p > 0.6 {
                occ_n += 1;
                // An occupied cell should lie within 2 cells of a wall or a box side.
                let near_wall = w.walls.iter().any(|s| seg_dist(s, x, y) < 2.0 * res)
                    || w.boxes.iter().any(|b| box_dist(b, x, y) < 2.0 * res);
                occ_ok += near_wall as usize;
            }
        }
    }
    let iou = inter as f64 / uni as f64;
    let occ_precision = occ_ok as f64 / occ_n.max(1) as f64;
    eprintln!(
        "map: free-space IoU {iou:.3}, occupied cells {occ_n}, within 10 cm of a surface {occ_precision:.3}"
    );
    assert!(iou > 0.85, "free IoU {iou}");
    assert!(
        occ_n > 1000 && occ_precision > 0.95,
        "{occ_n} {occ_precision}"
    );
}

fn seg_dist(s: &[[f64; 2]; 2], x: f64, y: f64) -> f64 {
    let (ax, ay, bx, by) = (s[0][0], s[0][1], s[1][0], s[1][1]);
    let (dx, dy) = (bx - ax, by - ay);
    let t = (((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
    (x - ax - t * dx).hypot(y - ay - t * dy)
}

fn box_dist(b: &Aabb, x: f64, y: f64) -> f64 {
    let dx = (b.min[0] - x).max(0.0).max(x - b.max[0]);
    let dy = (b.min[1] - y).max(0.0).max(y - b.max[1]);
    let outside = dx.hypot(dy);
    if outside > 0.0 {
        return outside;
    }
    (x - b.min[0])
        .min(b.max[0] - x)
        .min(y - b.min[1])
        .min(b.max[1] - y)
}

#[test]
fn folder_pipeline_writes_a_map_through_the_2d_mapper() {
    use slam::lidar3d::io::kitti_bin_bytes;
    use slam::lidar3d::pipeline::{CloudMapConfig, map_folder, write_outputs};
    let w = world();
    let wp = [[2.0, 2.0], [9.5, 2.0], [9.5, 3.2]];
    let truth = waypoint_trajectory(&wp, 0.8, 0.5, 0.35, 0.0, 3);
    let cfg = Vlp16Config {
        azimuth_step_deg: 1.0,
        seed: 2,
        ..Default::default()
    };
    let clouds = simulate(&w, &truth, &cfg).unwrap();
    let dir = tempfile::tempdir().unwrap();
    for (i, c) in clouds.iter().enumerate() {
        std::fs::write(dir.path().join(format!("{i:06}.bin")), kitti_bin_bytes(c)).unwrap();
    }
    let preset =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/slam/vlp16.json");
    let mcfg = CloudMapConfig::load(&preset).unwrap();
    let mut calls = 0;
    let run = map_folder(dir.path(), &mcfg, None, &mut |i, n| {
        calls += 1;
        assert!(i <= n);
    })
    .unwrap();
    assert_eq!(calls, clouds.len());
    assert_eq!(run.poses.len(), clouds.len());
    let last = truth[0] * run.poses[clouds.len() - 1];
    let err = (last.translation.vector - truth[clouds.len() - 1].translation.vector).norm();
    assert!(err < 0.1, "end-point error {err}");
    let out = tempfile::tempdir().unwrap();
    let (grid, _) = write_outputs(&run, &mcfg, dir.path(), out.path()).unwrap();
    for f in [
        "map.yaml",
        "map.pgm",
        "map.png",
        "trajectory.tum",
        "odometry3d.tum",
        "report.json",
    ] {
        assert!(out.path().join(f).is_file(), "{f} missing");
    }
    let (_, free, occ) = grid.counts();
    assert!(free > 5000 && occ > 300, "free {free}, occupied {occ}");
    let tum = std::fs::read_to_string(out.path().join("odometry3d.tum")).unwrap();
    assert_eq!(tum.lines().count(), clouds.len() + 1);
    // A bad preset names the file and the key.
    let bad = out.path().join("bad.json");
    std::fs::write(&bad, r#"{"lidar3d": {"odometry": {"scan_voxl": 0.25}}}"#).unwrap();
    let e = CloudMapConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("scan_voxl"), "{e}");
}
