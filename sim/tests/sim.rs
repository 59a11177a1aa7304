mod common;

use common::*;
use ogm::{Cell, Pose2, TrinaryGrid};
use sim::{Action, Param, SimConfig, SimError, Simulator, World};

#[test]
fn ranges_in_a_rectangular_room_match_analytic_distances() {
    let (w, h) = (4.0, 3.0);
    let (px, py) = (1.3, 1.1);
    let analytic = |phi: f64| {
        let (c, s) = (phi.cos(), phi.sin());
        let tx = if c > 1e-12 {
            (w - px) / c
        } else if c < -1e-12 {
            -px / c
        } else {
            f64::INFINITY
        };
        let ty = if s > 1e-12 {
            (h - py) / s
        } else if s < -1e-12 {
            -py / s
        } else {
            f64::INFINITY
        };
        tx.min(ty)
    };
    // Exact engine: exact to rounding.
    let cfg = exact_config(px, py, 20.0);
    let sim = Simulator::new(
        World::from_plan(&rect_plan(w, h), &cfg, 0).unwrap(),
        &cfg,
        0,
    )
    .unwrap();
    let pose = sim.true_pose();
    let scan = sim.laser_scan(&pose);
    assert_eq!(scan.ranges.len(), 360);
    for (a, (&r, &hit)) in scan.angles.iter().zip(scan.ranges.iter().zip(&scan.hits)) {
        assert!(hit);
        let want = analytic(pose.yaw + a);
        assert!((r - want).abs() < 1e-9, "beam {a}: {r} vs {want}");
    }
    // PseudoSLAM engine: within the pixel quantisation (first obstacle pixel, rounded samples).
    let mut cfg = preset("pseudoslam-gym");
    cfg.laser.fov_deg = 360.0;
    cfg.laser.range_m = 6.0;
    let world = World::from_plan(&rect_plan(w, h), &cfg, 0).unwrap();
    let sim = Simulator::new(world, &cfg, 0).unwrap();
    let pose = Pose2::new(px, py, 0.3);
    let scan = sim.laser_scan(&pose);
    let res = cfg.resolution_m;
    for (a, &r) in scan.angles.iter().zip(&scan.ranges) {
        let phi = pose.yaw + a;
        let want = analytic(phi);
        // The first obstacle pixel lies one pixel beyond the wall (boundary pixels are free),
        // stretched by the incidence angle, plus half a pixel of sample rounding.
        let (c, s) = (phi.cos().abs(), phi.sin().abs());
        let cos_inc = if (w - px) / phi.cos().abs().max(1e-12) <= want + 1e-9
            || px / c.max(1e-12) <= want + 1e-9
        {
            c
        } else {
            s
        };
        let tol = res * (1.0 / cos_inc.max(0.25) + 1.0);
        assert!((r - want).abs() <= tol, "grid beam {a}: {r} vs {want}");
    }
}

fn outputs(cfg: &SimConfig, seed: u64, dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let world = World::from_plan(&plan, cfg, seed).unwrap();
    let mut sim = Simulator::new(world, cfg, seed).unwrap();
    run_random(&mut sim, 80, seed);
    sim::output::write_episode(&sim, seed, dir).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().to_string(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

#[test]
fn same_seed_gives_identical_output_bytes() {
    let mut cfg = preset("gan-slam");
    // Make sure every error model fires in 80 steps.
    cfg.errors.heading.jump_prob = Param::Fixed(0.05);
    cfg.errors.glass.wall_fraction = Param::Fixed(0.3);
    let t = tempfile::tempdir().unwrap();
    let a = outputs(&cfg, 7, &t.path().join("a"));
    let b = outputs(&cfg, 7, &t.path().join("b"));
    let c = outputs(&cfg, 8, &t.path().join("c"));
    let names: Vec<_> = a.iter().map(|f| f.0.as_str()).collect();
    for want in [
        "clean.pgm",
        "clean.yaml",
        "error_free.pgm",
        "erroneous.pgm",
        "erroneous.yaml",
        "errors.json",
        "preview.png",
        "trajectory_estimated.csv",
        "trajectory_true.csv",
    ] {
        assert!(names.contains(&want), "missing {want}: {names:?}");
    }
    assert_eq!(a, b);
    let get =
        |v: &Vec<(String, Vec<u8>)>, n: &str| v.iter().find(|f| f.0 == n).map(|f| f.1.clone());
    assert_ne!(get(&a, "erroneous.pgm"), get(&c, "erroneous.pgm"));
    // The clean map does not depend on the seed.
    assert_eq!(get(&a, "clean.pgm"), get(&c, "clean.pgm"));
}

#[test]
fn zero_severities_make_the_erroneous_map_the_error_free_map() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let mut cfg = preset("gan-slam").without_errors();
    // Even with large magnitudes configured, severity 0 switches everything off.
    cfg.errors.heading.jump_prob = Param::Fixed(1.0);
    cfg.errors.glass.wall_fraction = Param::Fixed(1.0);
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 3).unwrap(), &cfg, 3).unwrap();
    run_random(&mut sim, 100, 3);
    assert!(sim.error_params().is_error_free());
    assert_eq!(sim.observed_map(), sim.error_free_map());
    assert_eq!(sim.true_pose(), sim.estimated_pose());
    // And with the preset's severities the maps differ.
    let cfg = preset("gan-slam");
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 3).unwrap(), &cfg, 3).unwrap();
    run_random(&mut sim, 100, 3);
    assert_ne!(sim.observed_map(), sim.error_free_map());
    assert_ne!(sim.true_pose(), sim.estimated_pose());
}

/// Cells with `class` in `a` but not in `b`.
fn only_in(a: &TrinaryGrid, b: &TrinaryGrid, class: Cell) -> Vec<(usize, usize)> {
    a.iter_cells()
        .filter(|(c, v)| **v == class && b.get(c.0, c.1) != Some(&class))
        .map(|(c, _)| c)
        .collect()
}

#[test]
fn glass_walls_put_mapped_cells_outside_the_plan() {
    let mut cfg = exact_config(2.0, 1.5, 0.0);
    cfg.margin_m = 2.0;
    cfg.laser.range_m = 5.0;
    cfg.errors.glass.severity = 1.0;
    cfg.errors.glass.wall_fraction = Param::Fixed(1.0);
    cfg.errors.glass.pass_prob = Param::Fixed(1.0);
    cfg.errors.glass.min_length_m = 0.0;
    cfg.errors.glass.max_incidence_deg = 90.0;
    let plan = rect_plan(4.0, 3.0);
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 1).unwrap(), &cfg, 1).unwrap();
    sim.step(Action::Left);
    // Beyond the walls = unknown in the clean map (which draws the walls as occupied cells).
    let beyond: Vec<bool> = sim
        .clean_map()
        .data()
        .iter()
        .map(|c| *c == Cell::Unknown)
        .collect();
    let outside = |m: &TrinaryGrid| {
        m.data()
            .iter()
            .zip(&beyond)
            .filter(|(c, b)| **b && **c == Cell::Free)
            .count()
    };
    let err = outside(&sim.observed_map());
    let ef = outside(&sim.error_free_map());
    assert_eq!(ef, 0, "error-free map sees nothing beyond the walls");
    // Beams reach up to 5 m: most of the 2 m margin ring around the room is mapped free.
    let margin_cells = beyond.iter().filter(|b| **b).count();
    assert!(
        err as f64 > 0.5 * margin_cells as f64,
        "{err} of {margin_cells} outside cells mapped"
    );
}

#[test]
fn a_heading_jump_rotates_walls_observed_after_it_by_the_jump_angle() {
    let mut cfg = exact_config(3.0, 2.0, 0.0);
    cfg.robot.turn_deg = 0.5;
    cfg.errors.heading.severity = 1.0;
    cfg.errors.heading.drift_deg_per_m = Param::Fixed(0.0);
    cfg.errors.heading.jump_prob = Param::Fixed(1.0);
    cfg.errors.heading.jump_deg = Param::Fixed(8.0);
    let plan = rect_plan(6.0, 4.0);
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 5).unwrap(), &cfg, 5).unwrap();
    sim.step(Action::Left);
    let jump = sim.error_events()[0].value;
    assert!((jump.abs() - 8f64.to_radians()).abs() < 1e-12);
    let err = sim.observed_map();
    let ef = sim.error_free_map();
    let moved = only_in(&err, &ef, Cell::Occupied);
    assert!(moved.len() > 100, "{} rotated wall cells", moved.len());
    let meta = *err.meta();
    let c = sim.true_pose();
    let occupied_near = |x: f64, y: f64| {
        let (ix, iy) = meta.world_to_cell_unbounded(x, y);
        (-1..=1).any(|dy| (-1..=1).any(|dx| ef.get_i(ix + dx, iy + dy) == Some(&Cell::Occupied)))
    };
    // Find the rotation about the robot that puts the new walls back on the true walls.
    let mut scores = Vec::new();
    for k in -160..=160 {
        let alpha = (k as f64 * 0.1).to_radians();
        let (s, co) = (-alpha).sin_cos();
        let n = moved
            .iter()
            .filter(|&&(ix, iy)| {
                let (x, y) = meta.cell_center(ix, iy);
                let (dx, dy) = (x - c.x, y - c.y);
                occupied_near(c.x + co * dx - s * dy, c.y + s * dx + co * dy)
            })
            .count();
        scores.push((n, alpha));
    }
    // Centre of the best-scoring plateau (the 1-cell tolerance makes it a few tenths wide).
    let top = scores.iter().map(|s| s.0).max().unwrap();
    let plateau: Vec<f64> = scores.iter().filter(|s| s.0 == top).map(|s| s.1).collect();
    let best = (top, plateau.iter().sum::<f64>() / plateau.len() as f64);
    assert!(
        (best.1 - jump).abs() < 0.5f64.to_radians(),
        "measured {}°, jump {}°",
        best.1.to_degrees(),
        jump.to_degrees()
    );
    assert!(best.0 as f64 > 0.9 * moved.len() as f64);
}

#[test]
fn odometry_drift_shifts_later_walls_by_the_drift() {
    let mut cfg = exact_config(1.0, 1.0, 0.0);
    cfg.errors.odometry.severity = 1.0;
    cfg.errors.odometry.scale_error = Param::Fixed(0.1);
    cfg.errors.odometry.trans_sigma_per_sqrt_m = Param::Fixed(0.0);
    cfg.errors.odometry.rot_sigma_deg_per_sqrt_m = Param::Fixed(0.0);
    cfg.errors.odometry.rot_sigma_deg_per_sqrt_rad = Param::Fixed(0.0);
    let plan = rect_plan(10.0, 2.0);
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 2).unwrap(), &cfg, 2).unwrap();
    for _ in 0..10 {
        assert!(sim.step(Action::Forward).moved);
    }
    let (t, e) = (sim.true_pose(), sim.estimated_pose());
    assert!((t.x - 4.0).abs() < 1e-9);
    let drift = e.x - t.x;
    assert!((drift - 0.3).abs() < 1e-9, "drift {drift}");
    assert!((e.y - t.y).abs() < 1e-9);
    // The far wall (x = 10) seen from the last pose is mapped `drift` further.
    let meta = *sim.observed_map().meta();
    let far_wall_x = |m: &TrinaryGrid| {
        let iy = meta.world_to_cell(5.0, 1.0).unwrap().1;
        (0..meta.width)
            .rev()
            .find(|&ix| m.get(ix, iy) == Some(&Cell::Occupied))
            .map(|ix| meta.cell_center(ix, iy).0)
    };
    let shift =
        far_wall_x(&sim.observed_map()).unwrap() - far_wall_x(&sim.error_free_map()).unwrap();
    assert!(
        (shift - drift).abs() <= meta.resolution,
        "wall shifted {shift} m, drift {drift} m"
    );
}

#[test]
fn sensor_noise_blurs_ranges_but_stays_near_the_walls() {
    let mut cfg = exact_config(2.0, 1.5, 0.0);
    cfg.errors.sensor_noise.severity = 1.0;
    cfg.errors.sensor_noise.range_sigma_m = Param::Fixed(0.05);
    cfg.errors.sensor_noise.spurious_prob = Param::Fixed(0.0);
    cfg.errors.sensor_noise.dropout_prob = Param::Fixed(0.0);
    let plan = rect_plan(4.0, 3.0);
    let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 4).unwrap(), &cfg, 4).unwrap();
    for _ in 0..20 {
        sim.step(Action::Left);
    }
    let extra = only_in(&sim.observed_map(), &sim.error_free_map(), Cell::Occupied);
    assert!(!extra.is_empty());
    let meta = *sim.observed_map().meta();
    // Every spurious wall cell is within 4σ of a true wall.
    for (ix, iy) in extra {
        let (x, y) = meta.cell_center(ix, iy);
        let d = x
            .abs()
            .min((4.0 - x).abs())
            .min(y.abs())
            .min((3.0 - y).abs());
        assert!(
            d < 0.2 + meta.resolution,
            "cell at ({x}, {y}) is {d} m from a wall"
        );
    }
}

#[test]
fn coverage_grows_monotonically_and_matches_the_step_rewards() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    for name in ["gan-slam", "pseudoslam-gym", "pseudoslam-demo"] {
        let cfg = preset(name);
        let mut sim = Simulator::new(World::from_plan(&plan, &cfg, 11).unwrap(), &cfg, 11).unwrap();
        let c0 = sim.coverage();
        assert!(c0 > 0.0);
        let results = run_random(&mut sim, 150, 11);
        let mut prev = c0;
        let mut cells = 0;
        for r in &results {
            assert!(r.coverage >= prev, "{name}: coverage fell");
            prev = r.coverage;
            cells += r.newly_observed_plan_cells;
        }
        let n = sim.world().n_plan_free() as f64;
        assert!((c0 + cells as f64 / n - sim.coverage()).abs() < 1e-12);
        assert!(
            sim.coverage() > c0,
            "{name}: random walk observed nothing new"
        );
        // Coverage equals a full recount of the error-free map.
        let ef = sim.error_free_builder().observed();
        let recount = ef
            .iter()
            .zip(sim.world().plan_free())
            .filter(|(o, f)| **o && **f)
            .count();
        assert!((recount as f64 / n - sim.coverage()).abs() < 1e-12);
    }
}

#[test]
fn a_blocked_move_does_not_move() {
    // Facing the wall 0.3 m away with a 0.2 m radius: the first 0.15 m sub-step is too far.
    let mut cfg = exact_config(3.7, 1.5, 0.0);
    cfg.robot.step_m = 1.0;
    let mut sim = Simulator::new(
        World::from_plan(&rect_plan(4.0, 3.0), &cfg, 0).unwrap(),
        &cfg,
        0,
    )
    .unwrap();
    let before = sim.true_pose();
    let r = sim.step(Action::Forward);
    assert!(r.blocked && !r.moved);
    assert_eq!(sim.true_pose(), before);
    assert!(sim.crashed());
    // Turning is always possible, and then moving away works.
    for _ in 0..18 {
        assert!(sim.step(Action::Left).moved);
    }
    let r = sim.step(Action::Forward);
    assert!(r.moved && !r.blocked);
    assert!((sim.true_pose().x - 2.7).abs() < 1e-9);
}

#[test]
fn random_starts_keep_clear_of_walls_and_move_to_follows_a_path() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let cfg = preset("gan-slam");
    let world = World::from_plan(&plan, &cfg, 0).unwrap();
    let mut sim = Simulator::new(world, &cfg, 9).unwrap();
    for _ in 0..20 {
        let p = sim.true_pose();
        assert!(sim.world().in_plan([p.x, p.y]));
        assert!(sim.world().index().min_distance([p.x, p.y], 1.0) >= cfg.start.clearance_m);
        sim.reset().unwrap();
    }
    let mut cfg = exact_config(1.0, 1.0, 0.0);
    cfg.robot.substep_m = 0.1;
    let mut sim = Simulator::new(
        World::from_plan(&rect_plan(4.0, 3.0), &cfg, 0).unwrap(),
        &cfg,
        0,
    )
    .unwrap();
    let r = sim.move_to(Pose2::new(3.0, 2.0, 1.0));
    assert!(r.moved && !r.blocked);
    assert_eq!(r.scans, 23); // ceil(2.236 / 0.1) sub-steps
    assert_eq!(sim.true_pose(), Pose2::new(3.0, 2.0, 1.0));
    let r = sim.move_to(Pose2::new(5.0, 2.0, 1.0));
    assert!(r.blocked);
    assert!(sim.true_pose().x <= 3.8 + 1e-9 && sim.true_pose().x > 3.6);
}

fn config_error(json_edit: impl Fn(&mut serde_json::Value)) -> String {
    let text = std::fs::read_to_string(repo().join("configs/sim/gan-slam.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    json_edit(&mut v);
    SimConfig::from_json(&v.to_string(), "test.json")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_configs_and_plans_get_errors_naming_the_key_or_plan() {
    let e = config_error(|v| v["laser"]["range_m"] = (-1.0).into());
    assert!(e.contains("laser.range_m") && e.contains("positive"), "{e}");
    let e = config_error(|v| v["laser"]["fov_deg"] = 400.0.into());
    assert!(e.contains("laser.fov_deg") && e.contains("360"), "{e}");
    let e = config_error(|v| v["laser"]["range"] = 3.0.into());
    assert!(
        e.contains("unknown field `range`") && e.contains("test.json"),
        "{e}"
    );
    let e =
        config_error(|v| v["errors"]["odometry"]["scale_error"] = serde_json::json!([0.2, 0.1]));
    assert!(e.contains("errors.odometry.scale_error"), "{e}");
    let e = config_error(|v| v["map"]["p_hit"] = 0.3.into());
    assert!(e.contains("map.p_hit"), "{e}");
    let e = config_error(|v| {
        v["engine"] = "pseudoslam".into();
        v["resolution_m"] = 0.05.into();
    });
    assert!(e.contains("errors.sensor_noise"), "{e}");
    // The real-map models' keys are range-checked by name too.
    let e = config_error(|v| v["furniture"]["clutter"] = serde_json::json!({ "chairs": 1000000 }));
    assert!(
        e.contains("furniture.clutter.chairs") && e.contains("1000"),
        "{e}"
    );
    let e =
        config_error(|v| v["errors"]["people"] = serde_json::json!({ "severity": 1, "count": -1 }));
    assert!(e.contains("errors.people.count"), "{e}");
    let e = config_error(|v| {
        v["errors"]["people"] = serde_json::json!({ "severity": 1, "count": 2, "radius_m": 0 })
    });
    assert!(e.contains("errors.people.radius_m"), "{e}");
    let e = config_error(|v| v["errors"]["glass"]["doors"] = serde_json::json!([3, 1]));
    assert!(e.contains("errors.glass.doors"), "{e}");
    let e = config_error(|v| {
        v["errors"]["glass"]["doors"] = 1.into();
        v["errors"]["glass"]["door_width_m"] = 1e30.into();
    });
    assert!(e.contains("errors.glass.door_width_m"), "{e}");

    let mut cfg = preset("gan-slam");
    cfg.resolution_m = 0.0005;
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let e = World::from_plan(&plan, &cfg, 0).unwrap_err();
    assert!(matches!(e, SimError::TooLarge { .. }));
    assert!(
        e.to_string().contains("1f99717550c31ae321ca2313edceedcc")
            && e.to_string().contains("max_cells"),
        "{e}"
    );

    // A room narrower than the robot.
    let cfg = preset("gan-slam");
    let tiny = rect_plan(0.3, 5.0);
    let world = World::from_plan(&tiny, &cfg, 0).unwrap();
    let e = Simulator::new(world, &cfg, 0).err().unwrap();
    assert!(matches!(e, SimError::NoFreeSpace { .. }), "{e}");
    assert!(e.to_string().contains("rect_0.3x5"), "{e}");
}

#[test]
fn furniture_is_seeded_clear_of_walls_and_occludes() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    let mut cfg = preset("gan-slam");
    cfg.furniture.count = 5;
    let a = World::from_plan(&plan, &cfg, 1).unwrap();
    let b = World::from_plan(&plan, &cfg, 1).unwrap();
    let c = World::from_plan(&plan, &cfg, 2).unwrap();
    assert_eq!(a.furniture(), b.furniture());
    assert_ne!(a.furniture(), c.furniture());
    assert!(!a.furniture().is_empty());
    assert!(a.n_free() < a.n_plan_free());
    for poly in a.furniture() {
        for v in poly {
            assert!(a.in_plan(*v));
        }
    }
}

/// PseudoSLAM's beam, transcribed directly (no padded grid, no seen-cell or beam skipping, no
/// direction cache): samples at integer radii rounded half to even; the last one written is the
/// first obstacle at r > 0, or the one before the grid's edge, or the range.
fn reference_beam(world: &World, col: f64, row: f64, phi: f64, range_px: usize) -> Vec<(i64, i64)> {
    let (s, c) = (phi.sin(), phi.cos());
    let mut out = Vec::new();
    for r in 0..=range_px {
        let rf = r as f64;
        let ix = (col + c * rf).round_ties_even() as i64;
        let iy = (row + s * rf).round_ties_even() as i64;
        if world.meta().checked(ix, iy).is_none() {
            break;
        }
        out.push((ix, iy));
        if r > 0 && world.is_occupied_cell(ix, iy) {
            break;
        }
    }
    out
}

#[test]
fn pixel_engine_fast_paths_equal_a_direct_transcription_of_the_original_scan() {
    let plan = sample_plan("1f99717550c31ae321ca2313edceedcc");
    for name in ["pseudoslam-gym", "pseudoslam-demo"] {
        let mut cfg = preset(name);
        cfg.errors.pseudoslam.severity = 0.0; // the error-free map alone
        cfg.start.random = true;
        let world = World::from_plan(&plan, &cfg, 5).unwrap();
        let meta = *world.meta();
        let range_px = (cfg.laser.range_m / cfg.resolution_m).round_ties_even() as usize;
        let mut sim = Simulator::new(world.clone(), &cfg, 5).unwrap();
        let offsets: Vec<f64> = sim
            .laser_scan(&sim.true_pose())
            .angles
            .iter()
            .map(|a| -a)
            .collect();
        let mut want: Vec<Option<bool>> = vec![None; meta.len()];
        let scan_into = |want: &mut Vec<Option<bool>>, p: &Pose2| {
            let (gx, gy) = meta.world_to_grid(p.x, p.y);
            for a in &offsets {
                for (ix, iy) in reference_beam(&world, gx - 0.5, gy - 0.5, p.yaw - a, range_px) {
                    want[meta.index(ix as usize, iy as usize)] =
                        Some(world.is_occupied_cell(ix, iy));
                }
            }
        };
        let mut turns = 0;
        for (i, a) in sim::random_actions(250, 77).into_iter().enumerate() {
            // Turns in place exercise the skipped repeated beams; "LLRRF" revisits, at the next
            // position, headings already cast at the previous one (which must not be skipped).
            let pattern = [
                Action::Left,
                Action::Left,
                Action::Right,
                Action::Right,
                Action::Forward,
            ];
            let a = if i % 20 < 5 { a } else { pattern[i % 5] };
            turns += usize::from(a != Action::Forward);
            sim.step(a);
        }
        assert!(turns > 100);
        for p in sim.trajectory_true() {
            scan_into(&mut want, &Pose2::new(p.x, p.y, p.yaw));
        }
        // Scans from outside the grid and on its edge take the bounds-checked path.
        let edge = [
            Pose2::new(meta.origin.x - 0.7, meta.origin.y + 1.0, 0.3),
            Pose2::new(meta.origin.x + 0.01, meta.origin.y + 0.01, 0.8),
        ];
        for p in &edge {
            sim.scan_from(*p);
            scan_into(&mut want, p);
        }
        let got = sim.error_free_map();
        let mut observed = 0;
        for (i, w) in want.iter().enumerate() {
            let expect = match w {
                None => Cell::Unknown,
                Some(true) => Cell::Occupied,
                Some(false) => Cell::Free,
            };
            assert_eq!(got.data()[i], expect, "{name}: cell {i}");
            observed += usize::from(w.is_some());
        }
        assert_eq!(sim.error_free_builder().n_observed(), observed);
        assert!(observed > 1000, "{name}: only {observed} cells observed");
        // The laser scan's ranges agree too, in and outside the grid.
        let res = meta.resolution;
        for p in sim.trajectory_true().iter().step_by(7) {
            let pose = Pose2::new(p.x, p.y, p.yaw);
            let scan = sim.laser_scan(&pose);
            let (gx, gy) = meta.world_to_grid(p.x, p.y);
            for (k, a) in offsets.iter().enumerate() {
                let b = reference_beam(&world, gx - 0.5, gy - 0.5, p.yaw - a, range_px);
                let hit = b.len() > 1 && {
                    let (ix, iy) = b[b.len() - 1];
                    world.is_occupied_cell(ix, iy)
                };
                assert_eq!(scan.hits[k], hit, "{name}: beam {k} hit");
                if hit {
                    assert_eq!(scan.ranges[k], (b.len() - 1) as f64 * res);
                }
            }
        }
    }
}
