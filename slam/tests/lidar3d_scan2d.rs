//! 3-D → 2-D: azimuth binning on crafted points (±π included) and pose projection.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use slam::lidar3d::scan2d::{ScanParams, azimuth_bin, cloud_to_scan, level_rotation, project_pose};

fn params(bins: usize) -> ScanParams {
    ScanParams {
        z_min: -0.2,
        z_max: 0.2,
        range_min: 0.1,
        range_max: 20.0,
        bins,
    }
}

#[test]
fn bins_are_half_open_and_pi_wraps_to_the_first_bin() {
    let n = 360;
    assert_eq!(azimuth_bin(-PI, n), Some(0));
    assert_eq!(azimuth_bin(PI, n), Some(0)); // +π ≡ −π: normalised, not out of bounds
    assert_eq!(azimuth_bin(PI - 1e-12, n), Some(n - 1)); // just below +π: last bin, clamped
    assert_eq!(azimuth_bin(0.0, n), Some(180));
    assert_eq!(azimuth_bin(-1e-12, n), Some(179));
    assert_eq!(azimuth_bin(3.0 * PI / 2.0, n), Some(90)); // ≡ −π/2
    assert_eq!(azimuth_bin(f64::NAN, n), None);
    assert_eq!(azimuth_bin(1.0, 0), None);
}

#[test]
fn crafted_points_nearest_return_per_bin() {
    let up = UnitQuaternion::identity();
    let pts = [
        [2.0f32, 0.0, 0.0],   // a = 0 → bin 2 of 4 ([0, π/2))
        [1.0, 0.0, 0.1],      // nearer, same bin: wins
        [3.0, 0.0, 0.5],      // above the band: dropped
        [0.0, 2.5, 0.0],      // a = π/2 → bin 3
        [-4.0, 0.0, 0.0],     // a = +π exactly → bin 0 (wraps with −π)
        [-4.0, -1e-7, 0.0],   // a ≈ −π → bin 0; farther than the π point? equal-ish
        [-1.0, -1.0, 0.0],    // a = −3π/4 → bin 0, nearest there (√2)
        [0.0, -3.0, 0.0],     // a = −π/2 → bin 1
        [0.05, 0.0, 0.0],     // inside range_min: dropped
        [f32::NAN, 1.0, 0.0], // dropped
        [25.0, 1.0, 0.0],     // beyond range_max: dropped
    ];
    let s = cloud_to_scan(&pts, &up, &params(4));
    assert_eq!(s.ranges.len(), 4);
    assert!((s.ranges[0] - 2f32.sqrt()).abs() < 1e-6, "{:?}", s.ranges);
    assert_eq!(s.ranges[1], 3.0);
    assert_eq!(s.ranges[2], 1.0);
    assert_eq!(s.ranges[3], 2.5);
    assert_eq!(s.angle_min, -PI);
    assert!((s.angle(0) - (-3.0 * PI / 4.0)).abs() < 1e-12);
    // Only the ±π points in bin 0 of 8: both 4 m.
    let s8 = cloud_to_scan(&[[-4.0, 0.0, 0.0], [-5.0, -1e-6, 0.0]], &up, &params(8));
    assert_eq!(s8.ranges[0], 4.0);
    assert!(s8.ranges[1..].iter().all(|r| r.is_nan()));
}

#[test]
fn tilted_sensor_is_levelled_and_pose_projects_to_se2() {
    // Sensor pitched 10° down, yawed 30°: a wall point 5 m ahead at sensor height appears at
    // z = +5 sin 10° in the sensor frame; levelling brings it back into the band.
    let pitch = 10f64.to_radians();
    let pose = Isometry3::from_parts(
        Translation3::new(1.0, 2.0, 0.7),
        UnitQuaternion::from_euler_angles(0.0, pitch, 30f64.to_radians()),
    );
    let sensor_from_world_dir = pose.rotation.inverse();
    let yaw_only = UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians());
    let ahead = sensor_from_world_dir * (yaw_only * nalgebra::Vector3::new(5.0, 0.0, 0.0));
    assert!((ahead.z - 5.0 * pitch.sin()).abs() < 1e-9);
    let p = [[ahead.x as f32, ahead.y as f32, ahead.z as f32]];
    let raw = cloud_to_scan(&p, &UnitQuaternion::identity(), &params(360));
    assert!(
        raw.ranges.iter().all(|r| r.is_nan()),
        "unlevelled point is above the band"
    );
    let lev = cloud_to_scan(&p, &level_rotation(&pose), &params(360));
    assert!((lev.ranges[180] - 5.0).abs() < 1e-5, "{}", lev.ranges[180]);
    let p2 = project_pose(&pose);
    assert!((p2.x - 1.0).abs() < 1e-12 && (p2.y - 2.0).abs() < 1e-12);
    assert!((p2.yaw - 30f64.to_radians()).abs() < 1e-9);
    // End point of bin 180 (heading 0 in the levelled frame) lands 5 m ahead along the yaw.
    let (ends, hit) = lev.endpoints(&p2, 0.0);
    assert_eq!(hit, vec![true]);
    let a = lev.angle(180) + 30f64.to_radians();
    assert!(
        (ends[0].0 - (1.0 + 5.0 * a.cos())).abs() < 1e-5
            && (ends[0].1 - (2.0 + 5.0 * a.sin())).abs() < 1e-5
    );
}

/// REP 117's codes for bins without a return, and what the mapper makes of them: only "nothing
/// within range" (+∞) clears space; a bin blanked by a too-close surface (−∞) or with no point
/// in the band (NaN) is no update, so a sensor beside a wall never clears space through it.
#[test]
fn empty_bins_follow_rep_117_and_only_far_ones_clear_space() {
    let up = UnitQuaternion::identity();
    // 4 bins: [−π, −π/2), [−π/2, 0), [0, π/2), [π/2, π).
    let pts = [
        [0.05, -0.05, 0.0], // bin 1: too close only → −∞
        [-30.0, -0.5, 0.0], // bin 0: beyond range only → +∞
        [1.0, 1.0, 0.0],    // bin 2: a real return, √2
        [0.02, 0.03, 0.0],  // bin 2 too: too close, but the real return wins
    ]; // bin 3: nothing → NaN
    let s = cloud_to_scan(&pts[1..], &up, &params(4));
    assert_eq!(s.ranges[0], f32::INFINITY, "{:?}", s.ranges);
    assert!(
        s.ranges[1].is_nan() && s.ranges[3].is_nan(),
        "{:?}",
        s.ranges
    );
    assert!((s.ranges[2] - 2f32.sqrt()).abs() < 1e-6, "{:?}", s.ranges);
    let s = cloud_to_scan(&pts[..1], &up, &params(4));
    assert_eq!(s.ranges[1], f32::NEG_INFINITY, "{:?}", s.ranges);
    // Free rays only from the +∞ bin.
    let s = cloud_to_scan(&pts, &up, &params(4));
    let (ends, hit) = s.endpoints(&slam_pose(), 5.0);
    assert_eq!(hit, vec![false, true], "{:?} {:?}", s.ranges, ends);
    // The mapper's scan: the far bin is a "no return", the others say nothing.
    let cfg = slam::lidar3d::Lidar3dConfig {
        scan: params(4),
        ..Default::default()
    };
    let ls = slam::lidar3d::pipeline::to_laser_scan(&pts, &Isometry3::identity(), &cfg, 0.0);
    assert!(
        ls.ranges[0] as f64 >= ls.range_max - 1e-6,
        "{:?}",
        ls.ranges
    );
    assert!(
        ls.ranges[1].is_nan() && ls.ranges[3].is_nan(),
        "{:?}",
        ls.ranges
    );
    let points = slam::submap::ScanPoints::from_scan(&ls, 0.1, 30.0, 5.0);
    assert_eq!((points.hits.len(), points.misses.len()), (1, 1));
}

fn slam_pose() -> ogm::Pose2 {
    ogm::Pose2::default()
}
