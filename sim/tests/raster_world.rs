//! A clean raster plan (a map_server image) as the simulator's world.
mod common;

use common::*;
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};
use sim::{Simulator, World};

/// A 4 × 3 m room drawn as an image at `res` m/pixel: 1-pixel walls, free inside, unknown
/// outside (as a drawn plan's surroundings).
fn drawn_room(res: f64) -> TrinaryGrid {
    let (w, h) = ((4.0 / res) as usize + 2, (3.0 / res) as usize + 2);
    let meta = GridMeta::new(w, h, res, Pose2::new(-res, -res, 0.0));
    let data = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                Cell::Occupied
            } else {
                Cell::Free
            }
        })
        .collect();
    TrinaryGrid::from_vec(meta, data).unwrap()
}

#[test]
fn raster_plan_walls_give_analytic_ranges_and_stay_closed() {
    // Drawn at 0.04 m, simulated at 0.05 m: the walls are resampled, never opened.
    let plan = drawn_room(0.04);
    let cfg = exact_config(1.3, 1.1, 20.0);
    let world = World::from_raster("room", &plan, &cfg, 0).unwrap();
    assert_eq!(world.plan_id(), "room");
    let free = world.n_plan_free() as f64 * 0.05 * 0.05;
    assert!((free - 12.0).abs() < 0.8, "{free} m² of floor");
    // Each wall side is one merged segment (plus the image border).
    assert!(
        world.segments().len() <= 12,
        "{} segments",
        world.segments().len()
    );
    let sim = Simulator::new(world, &cfg, 0).unwrap();
    let pose = sim.true_pose();
    let scan = sim.laser_scan(&pose);
    for (a, (&r, &hit)) in scan.angles.iter().zip(scan.ranges.iter().zip(&scan.hits)) {
        assert!(hit, "beam {a} left the room");
        let (c, s) = ((pose.yaw + a).cos(), (pose.yaw + a).sin());
        let tx = if c > 1e-9 {
            (4.0 - 1.3) / c
        } else if c < -1e-9 {
            -1.3 / c
        } else {
            1e9
        };
        let ty = if s > 1e-9 {
            (3.0 - 1.1) / s
        } else if s < -1e-9 {
            -1.1 / s
        } else {
            1e9
        };
        // The wall's inner face is on a 0.05 m cell edge near the drawn one.
        assert!(
            (r - tx.min(ty)).abs() < 0.1,
            "beam {a}: {r} vs {}",
            tx.min(ty)
        );
    }
    // The clean map is the room: free inside, walls around.
    let clean = sim.clean_map();
    let (_, f, o) = clean.counts();
    assert!(f > 4000 && o > 200, "free {f} occupied {o}");
}

#[test]
fn raster_world_is_seeded_and_refuses_a_plan_without_floor() {
    let plan = drawn_room(0.05);
    let mut cfg = exact_config(1.3, 1.1, 0.0);
    cfg.furniture.count = 3;
    let a = World::from_raster("room", &plan, &cfg, 4).unwrap();
    let b = World::from_raster("room", &plan, &cfg, 4).unwrap();
    assert_eq!(a.furniture(), b.furniture());
    assert_eq!(a.occupied(), b.occupied());
    assert!(
        !a.furniture().is_empty(),
        "furniture placed on a raster plan"
    );
    let walls = TrinaryGrid::new(*plan.meta(), Cell::Occupied);
    let e = World::from_raster("solid", &walls, &cfg, 4)
        .unwrap_err()
        .to_string();
    assert!(e.contains("solid") && e.contains("no free cell"), "{e}");
}
