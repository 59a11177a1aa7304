//! The mapper on simulated worlds (a tiny ray caster against wall segments).
use super::*;
use crate::matcher::tests::{Walls, cast};

/// A square ring corridor: outer 16 m × 16 m, inner block 10 m × 10 m, plus a few
/// obstacles so places are distinguishable.
fn ring() -> Vec<((f64, f64), (f64, f64))> {
    let mut w = Vec::new();
    let sq = |c: f64| {
        vec![
            ((-c, -c), (c, -c)),
            ((c, -c), (c, c)),
            ((c, c), (-c, c)),
            ((-c, c), (-c, -c)),
        ]
    };
    w.extend(sq(8.0));
    w.extend(sq(5.0));
    w.push(((6.0, -8.0), (6.0, -7.0)));
    w.push(((-8.0, 2.0), (-7.2, 2.0)));
    w.push(((1.0, 8.0), (1.0, 7.0)));
    w.push(((7.0, 3.0), (8.0, 4.0)));
    w
}

fn scan_at(walls: &Walls, truth: &Pose2, t: f64) -> LaserScan {
    let pts = cast(walls, truth, 360);
    let mut ranges = vec![81.83f32; 360];
    for (x, y) in pts.hits {
        let a = y.atan2(x);
        let i =
            (((a + std::f64::consts::PI) / std::f64::consts::TAU * 360.0).round() as usize) % 360;
        ranges[i] = x.hypot(y) as f32;
    }
    LaserScan {
        ranges,
        angle_min: -std::f64::consts::PI,
        angle_increment: std::f64::consts::TAU / 360.0,
        range_max: 81.83,
        timestamp: t,
        odom: Pose2::default(),
    }
}

/// Drive the ring once and a bit: ground truth every 0.5 m, heading along the corridor.
fn ring_path() -> Vec<Pose2> {
    let mut v = Vec::new();
    let corners: [(f64, f64); 6] = [
        (-6.5, -6.5),
        (6.5, -6.5),
        (6.5, 6.5),
        (-6.5, 6.5),
        (-6.5, -6.5),
        (6.5, -6.5),
    ];
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let yaw = (b.1 - a.1).atan2(b.0 - a.0);
        let n = 26;
        for k in 0..n {
            let t = k as f64 / n as f64;
            v.push(Pose2::new(
                a.0 + t * (b.0 - a.0),
                a.1 + t * (b.1 - a.1),
                yaw,
            ));
        }
    }
    v.truncate(26 * 4 + 10);
    v
}

fn run(loop_closure: bool) -> f64 {
    run_refined(loop_closure, 0)
}

fn run_refined(loop_closure: bool, refinement_rounds: usize) -> f64 {
    let walls = ring();
    let truth = ring_path();
    // Injected drift: every step's odometry turns 0.15° too far and overshoots 1 %.
    let mut odom = vec![truth[0]];
    for w in truth.windows(2) {
        let d = w[0].inverse().compose(&w[1]);
        let bad = Pose2::new(d.x * 1.01, d.y * 1.01, d.yaw + 0.15f64.to_radians());
        let last = *odom.last().unwrap();
        odom.push(last.compose(&bad));
    }
    let mut cfg = MapperConfig {
        num_range_data: 10,
        use_correlative_matching: false,
        optimize_every_n_nodes: 20,
        max_range: 12.0,
        ..MapperConfig::default()
    };
    // Local SLAM keeps the odometry (refinement off), so only the back end can fix it.
    cfg.refine.max_iterations = 0;
    cfg.loop_closure.enabled = loop_closure;
    cfg.loop_closure.sampling_ratio = 1.0;
    cfg.loop_closure.search.linear_search_window = 3.0;
    cfg.loop_closure.search.angular_search_window = 25f64.to_radians();
    cfg.loop_closure.min_score = 0.65;
    cfg.global_refinement.rounds = refinement_rounds;
    let mut m = Mapper2d::new(cfg);
    for (k, (t, o)) in truth.iter().zip(&odom).enumerate() {
        let s = scan_at(&walls, t, k as f64);
        m.insert(&s, *o);
    }
    let stats = m.finish();
    if loop_closure {
        assert!(stats.loop_constraints > 5, "{stats:?}");
    }
    // End-point error relative to the start (the frame is anchored at the first scan).
    let traj = m.trajectory();
    let gt = Trajectory::new(
        truth
            .iter()
            .enumerate()
            .map(|(k, p)| (k as f64, *p))
            .collect(),
    );
    crate::metrics::ate(&traj, &gt, 1e-6)
        .map(|a| a.rmse)
        .unwrap_or(f64::INFINITY)
}

/// Heading error (degrees) of the last node after a ring walk whose one in-place turn the
/// odometry misreports by 35°, beyond the ±10° local window.
fn turn_error(rescue_min_score: f64) -> (f64, bool) {
    let walls = ring();
    let mut truth: Vec<Pose2> = (0..6)
        .map(|k| Pose2::new(-6.5 + 0.5 * k as f64, -6.5, 0.0))
        .collect();
    let turn = Pose2::new(-4.0, -6.5, 40f64.to_radians());
    truth.push(turn);
    let mut odom = truth.clone();
    odom[6].yaw = 75f64.to_radians();
    let cfg = MapperConfig {
        max_range: 12.0,
        rescue_min_score,
        ..MapperConfig::default()
    };
    let mut m = Mapper2d::new(cfg);
    for (k, (t, o)) in truth.iter().zip(&odom).enumerate() {
        m.insert(&scan_at(&walls, t, 10.0 * k as f64), *o);
    }
    let last = &m.nodes()[m.nodes().len() - 1];
    let err = wrap_angle(last.local.yaw - turn.yaw).abs().to_degrees();
    (err, last.rescued)
}

#[test]
fn weak_matches_are_searched_again_with_the_wide_window() {
    let (off, rescued_off) = turn_error(0.0);
    assert!(off > 15.0 && !rescued_off, "without rescue: {off}°");
    // A threshold above every score: each match is checked against the wide window.
    let (on, rescued) = turn_error(0.99);
    assert!(
        rescued && on < 1.0,
        "with rescue: {on}° (rescued {rescued})"
    );
}

#[test]
fn loop_closure_removes_injected_drift() {
    let drifted = run(false);
    let closed = run(true);
    eprintln!("ATE without loop closure {drifted}, with {closed}");
    assert!(drifted > 0.3, "odometry-only ATE {drifted}");
    assert!(
        closed < 0.15 && closed < 0.25 * drifted,
        "ATE {closed} vs {drifted} without loop closure"
    );
}

#[test]
fn global_refinement_reduces_the_error_left_by_loop_closure() {
    let closed = run_refined(true, 0);
    let refined = run_refined(true, 3);
    eprintln!("ATE after loop closure {closed}, after the global refinement {refined}");
    assert!(refined < 0.8 * closed, "ATE {refined} vs {closed}");
}

#[test]
fn config_rejects_unknown_and_bad_keys() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("c.json");
    std::fs::write(&p, r#"{"resolution": 0.05, "num_range_dta": 3}"#).unwrap();
    let e = MapperConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("c.json") && e.contains("num_range_dta"), "{e}");
    std::fs::write(&p, r#"{"hit_probability": 0.4}"#).unwrap();
    let e = MapperConfig::load(&p).unwrap_err().to_string();
    assert!(e.contains("hit_probability"), "{e}");
    std::fs::write(&p, r#"{"num_range_data": 12}"#).unwrap();
    assert_eq!(MapperConfig::load(&p).unwrap().num_range_data, 12);
}

/// Poses every `step` metres along straight legs between `corners`, heading along each leg,
/// with in-place turns of at most 0.3 rad at the corners.
fn walk(corners: &[(f64, f64)], step: f64) -> Vec<Pose2> {
    let mut v: Vec<Pose2> = Vec::new();
    for w in corners.windows(2) {
        let (a, b) = (w[0], w[1]);
        let yaw = (b.1 - a.1).atan2(b.0 - a.0);
        if let Some(&last) = v.last() {
            let turn = wrap_angle(yaw - last.yaw);
            let k = (turn.abs() / 0.3).ceil() as usize;
            for i in 1..=k {
                v.push(Pose2::new(a.0, a.1, last.yaw + turn * i as f64 / k as f64));
            }
        }
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / step).round() as usize;
        let first = if v.is_empty() { 0 } else { 1 };
        for i in first..=n {
            let t = i as f64 / n as f64;
            v.push(Pose2::new(
                a.0 + t * (b.0 - a.0),
                a.1 + t * (b.1 - a.1),
                yaw,
            ));
        }
    }
    v
}

/// Map `truth` in `walls` from the benchmark's noisy odometry (seed `seed`).
fn map_walk(walls: &Walls, truth: &[Pose2], cfg: MapperConfig, seed: u64) -> Mapper2d {
    let odom = crate::OdometryNoise::benchmark(seed).perturb(truth);
    let mut m = Mapper2d::new(cfg);
    for (k, (t, o)) in truth.iter().zip(&odom).enumerate() {
        m.insert(&scan_at(walls, t, k as f64), *o);
    }
    m.finish();
    assert_eq!(m.nodes().len(), truth.len(), "every pose becomes a node");
    m
}

/// Relative length error of a 40 m drive down a featureless corridor (walls only, far longer
/// than the laser's 8 m reach), mapped without loop closure.
fn corridor_length_error(cfg: MapperConfig, seed: u64) -> f64 {
    let walls = [
        ((-200.0, -1.2), (200.0, -1.2)),
        ((-200.0, 1.2), (200.0, 1.2)),
    ];
    let truth = walk(&[(0.0, 0.0), (40.0, 0.0)], 0.5);
    let cfg = MapperConfig {
        max_range: 8.0,
        num_range_data: 20,
        loop_closure: LoopClosure {
            enabled: false,
            ..cfg.loop_closure
        },
        ..cfg
    };
    let m = map_walk(&walls, &truth, cfg, seed);
    let (a, b) = (m.nodes()[0].global, m.nodes()[truth.len() - 1].global);
    ((b.x - a.x).hypot(b.y - a.y) - 40.0).abs() / 40.0
}

#[test]
fn a_featureless_corridor_keeps_its_length() {
    for seed in [1, 2] {
        let fused = corridor_length_error(MapperConfig::default(), seed);
        let match_alone = corridor_length_error(
            MapperConfig {
                match_information_scale: 0.0,
                ..MapperConfig::default()
            },
            seed,
        );
        eprintln!("seed {seed}: length error {fused:.4} fused, {match_alone:.4} match alone");
        assert!(fused < 0.02, "seed {seed}: length off by {fused}");
    }
}

/// Two identical rooms side by side (6 m apart, same furniture) off one corridor.
fn twin_rooms() -> Vec<((f64, f64), (f64, f64))> {
    let mut w = vec![
        ((-3.0, -1.0), (14.0, -1.0)),
        ((-3.0, -1.0), (-3.0, 1.0)),
        ((14.0, -1.0), (14.0, 1.0)),
        ((-3.0, 1.0), (0.0, 1.0)),
        ((11.0, 1.0), (14.0, 1.0)),
    ];
    for dx in [0.0, 6.0] {
        let room = [
            ((0.0, 1.0), (0.0, 6.0)),
            ((5.0, 1.0), (5.0, 6.0)),
            ((0.0, 6.0), (5.0, 6.0)),
            ((0.0, 1.0), (2.0, 1.0)),
            ((3.0, 1.0), (5.0, 1.0)),
            // A cupboard and a pillar.
            ((0.8, 4.5), (1.6, 4.5)),
            ((1.6, 4.5), (1.6, 5.2)),
            ((1.6, 5.2), (0.8, 5.2)),
            ((3.8, 2.5), (4.2, 2.5)),
            ((4.2, 2.5), (4.2, 2.9)),
            ((4.2, 2.9), (3.8, 2.9)),
            ((3.8, 2.9), (3.8, 2.5)),
        ];
        w.extend(
            room.iter()
                .map(|&((a, b), (c, d))| ((a + dx, b), (c + dx, d))),
        );
    }
    // The wall between the rooms' doors on the corridor side.
    w.push(((5.0, 1.0), (6.0, 1.0)));
    w
}

/// Accepted loop closures of `m` whose measurement is more than `off` metres from the truth.
fn wrong_loop_closures(m: &Mapper2d, truth: &[Pose2], off: f64) -> usize {
    m.constraints
        .iter()
        .filter(|c| c.3)
        .filter(|&&(s, n, rel, _)| {
            let first = m.submaps[s].nodes[0];
            let want = truth[first].inverse().compose(&truth[n]);
            (want.x - rel.x).hypot(want.y - rel.y) > off
        })
        .count()
}

#[test]
fn a_loop_closure_into_the_twin_room_is_rejected() {
    let walls = twin_rooms();
    let truth = walk(
        &[
            (-2.0, 0.0),
            (2.5, 0.0),
            (2.5, 4.0),
            (2.5, 0.0),
            (8.5, 0.0),
            (8.5, 4.0),
            (8.5, 0.0),
        ],
        0.35,
    );
    let cfg = MapperConfig {
        max_range: 12.0,
        num_range_data: 10,
        ..MapperConfig::default()
    };
    let mut lc = cfg.loop_closure;
    lc.sampling_ratio = 0.5;
    // Just wider than the rooms' 6 m spacing (the default is 7 m), to keep the test quick.
    lc.search.linear_search_window = 6.5;
    lc.search.angular_search_window = 0.2;
    let checked = map_walk(
        &walls,
        &truth,
        MapperConfig {
            loop_closure: lc,
            ..cfg.clone()
        },
        1,
    );
    // The same search without the reach bound and the residual check takes the twin room.
    let unchecked_lc = LoopClosure {
        reach_floor: 0.0,
        reach_per_metre: 0.0,
        max_residual_translation: 0.0,
        ..lc
    };
    let unchecked = map_walk(
        &walls,
        &truth,
        MapperConfig {
            loop_closure: unchecked_lc,
            ..cfg
        },
        1,
    );
    // Into the twin room: off by about the rooms' 6 m spacing (2 m tells it from an
    // imprecise match, which the 1 m residual check tolerates).
    let (wrong_checked, wrong_unchecked) = (
        wrong_loop_closures(&checked, &truth, 2.0),
        wrong_loop_closures(&unchecked, &truth, 2.0),
    );
    let imprecise = wrong_loop_closures(&checked, &truth, 0.5);
    let ate = |m: &Mapper2d| {
        let gt = Trajectory::new(
            truth
                .iter()
                .enumerate()
                .map(|(k, p)| (k as f64, *p))
                .collect(),
        );
        crate::metrics::ate(&m.trajectory(), &gt, 1e-6).map_or(f64::INFINITY, |a| a.rmse)
    };
    eprintln!(
        "closures into the twin room accepted: {wrong_checked} checked ({} accepted, {} rejected, \
         {imprecise} off by > 0.5 m), {wrong_unchecked} unchecked; ATE {:.3} vs {:.3} m",
        checked.stats().loop_constraints,
        checked.stats().loop_rejected,
        ate(&checked),
        ate(&unchecked)
    );
    assert!(
        wrong_unchecked > 0,
        "the twin rooms alias: the unchecked search takes one"
    );
    assert_eq!(wrong_checked, 0);
    assert!(ate(&checked) < 0.1, "ATE {}", ate(&checked));
}
