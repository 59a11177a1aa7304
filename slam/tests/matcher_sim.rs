//! The scan matcher against the simulator's laser: a submap built from one simulated scan of a
//! bundled HouseExpo plan, a second scan from a pose at a known offset, and the matcher (the
//! mapper's correlative search, then refinement) must recover that offset to within a cell.

use std::path::PathBuf;

use houseexpo::Plan;
use ogm::{LogOddsParams, Pose2, wrap_angle};
use sim::{SimConfig, Simulator, World};
use slam::Submap;
use slam::matcher::{CorrelativeParams, RefineParams, correlative_match, refine};
use slam::submap::ScanPoints;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The gan-slam simulator preset (180° / 8 m / 1° laser) with every error model off: the scans
/// are the true geometry, so any residual is the matcher's.
fn config() -> SimConfig {
    let cfg = SimConfig::load(&repo().join("configs/sim/gan-slam.json")).unwrap();
    cfg.without_errors()
}

/// A simulated scan in the sensor frame: returns as hits, no-return beams as 2 m free rays
/// (what `ScanPoints::from_scan` makes of a CARMEN scan).
fn points(sim: &Simulator, pose: &Pose2) -> ScanPoints {
    let scan = sim.laser_scan(pose);
    let mut p = ScanPoints::default();
    for ((&a, &r), &hit) in scan.angles.iter().zip(&scan.ranges).zip(&scan.hits) {
        if hit {
            p.hits.push((r * a.cos(), r * a.sin()));
        } else {
            p.misses.push((2.0 * a.cos(), 2.0 * a.sin()));
        }
    }
    p
}

#[test]
fn matcher_recovers_a_known_offset_between_two_simulated_scans() {
    let cfg = config();
    let res = 0.05;
    let plan =
        Plan::load(repo().join("houseexpo/samples/1f99717550c31ae321ca2313edceedcc.json")).unwrap();
    let world = World::from_plan(&plan, &cfg, 1).unwrap();
    let starts = world.sample_free_poses(4, 0.5, 21).unwrap();
    let sim = Simulator::new(world, &cfg, 1).unwrap();
    // Offsets of the second scan in the first scan's frame: what one motion-filtered step of
    // the mapper looks like (up to 0.17 m and 8°), inside the ±0.2 m / ±10° search window.
    let offsets = [
        Pose2::new(0.12, -0.09, 6f64.to_radians()),
        Pose2::new(-0.08, 0.15, -8f64.to_radians()),
        Pose2::new(0.16, 0.05, 3f64.to_radians()),
        Pose2::new(0.03, -0.14, -5f64.to_radians()),
    ];
    let mut checked = 0;
    for (a, offset) in starts.iter().zip(&offsets) {
        let b = a.compose(offset);
        if sim.world().collides([b.x, b.y], 0.2) {
            continue;
        }
        let first = points(&sim, a);
        let second = points(&sim, &b);
        assert!(first.hits.len() > 60 && second.hits.len() > 60);
        // The submap's frame is the first scan's pose; insert it a few times as consecutive
        // scans from a standing robot would, so its cells are well above the prior.
        let mut sub = Submap::new(*a, res, LogOddsParams::default(), 2.0, 0.1);
        for _ in 0..3 {
            sub.insert(*a, first.clone());
        }
        let view = sub.view().clone();
        // The odometry guess: the robot did not move.
        let (c, score) =
            correlative_match(&view, &second.hits, a, &CorrelativeParams::default(), 0.1).unwrap();
        let f = refine(&view, &second.hits, &c, &c, &RefineParams::default(), 0.1);
        let got = a.inverse().compose(&f);
        let trans_err = (got.x - offset.x).hypot(got.y - offset.y);
        let rot_err = wrap_angle(got.yaw - offset.yaw).abs();
        assert!(
            trans_err < res,
            "start {a:?} offset {offset:?}: recovered {got:?} (score {score:.3}), {trans_err:.3} m off"
        );
        assert!(
            rot_err < 1f64.to_radians(),
            "start {a:?} offset {offset:?}: recovered {got:?}, {:.2}° off",
            rot_err.to_degrees()
        );
        // The matcher must actually have moved: the guess was a full offset away.
        assert!((c.x - a.x).hypot(c.y - a.y) > 0.05);
        checked += 1;
    }
    assert!(
        checked >= 3,
        "only {checked} offset poses were collision-free"
    );
}
