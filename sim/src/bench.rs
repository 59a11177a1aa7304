//! Simulator speed measurement (used by `ganslam bench --what sim` and
//! `cargo run --release -p sim --example bench_sim`). Speed targets live here, never in tests.
use std::time::Instant;

/// On-CPU time of the calling thread (s), from /proc/thread-self/schedstat, so that results on a
/// shared, loaded machine measure our work rather than the wait for a core; wall time elsewhere.
pub struct Clock {
    wall: Instant,
    cpu0: Option<u64>,
}

fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

impl Clock {
    pub fn start() -> Clock {
        Clock {
            wall: Instant::now(),
            cpu0: thread_cpu_ns(),
        }
    }
    pub fn seconds(&self) -> f64 {
        match (self.cpu0, thread_cpu_ns()) {
            (Some(a), Some(b)) => (b.saturating_sub(a)) as f64 * 1e-9,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }
}

use houseexpo::Plan;
use ogm::Pose2;

use crate::{SimConfig, SimError, Simulator, World};

/// The original's single-core figures (pseudoslam_bench.md §1): steps/s of `moveRobot`, ms per
/// `build_map` scan, steps/s of two one-thread processes together.
pub fn original(preset: &str) -> Option<(f64, f64, f64)> {
    match preset {
        "pseudoslam-gym" => Some((452.0, 0.559, 1014.0)),
        "pseudoslam-demo" => Some((547.0, 2.158, 1022.0)),
        _ => None,
    }
}

pub const STEPS: usize = 200;
pub const SCAN_POSES: usize = 100;

#[derive(Default, Clone, Copy)]
pub struct Totals {
    pub scans: usize,
    pub scan_s: f64,
    pub cast_s: f64,
    pub steps: usize,
    pub step_scans: usize,
    pub step_s: f64,
    pub episode_s: f64,
    pub episodes: usize,
}

impl Totals {
    pub fn merge(mut self, o: Totals) -> Totals {
        self.scans += o.scans;
        self.scan_s += o.scan_s;
        self.cast_s += o.cast_s;
        self.steps += o.steps;
        self.step_scans += o.step_scans;
        self.step_s += o.step_s;
        self.episode_s += o.episode_s;
        self.episodes += o.episodes;
        self
    }
}

/// One plan: scans at random free poses (cast only, and cast + map update), then an episode of
/// 200 random actions (world build and map export timed separately).
pub fn bench_plan(plan: &Plan, cfg: &SimConfig, seed: u64) -> Result<Totals, SimError> {
    let t_ep = Clock::start();
    let world = World::from_plan(plan, cfg, seed)?;
    let mut sim = Simulator::new(world, cfg, seed)?;
    let build_s = t_ep.seconds();
    let poses: Vec<Pose2> =
        sim.world()
            .sample_free_poses(SCAN_POSES, cfg.robot.radius_m, 7 + seed)?;
    let t = Clock::start();
    let mut rays = 0usize;
    for p in &poses {
        rays += sim.laser_scan(p).hits.iter().filter(|h| **h).count();
    }
    let cast_s = t.seconds();
    std::hint::black_box(rays);
    let t = Clock::start();
    for p in &poses {
        sim.scan_from(*p);
    }
    let scan_s = t.seconds();

    let t_ep2 = Clock::start();
    sim.reset()?;
    let actions = crate::random_actions(STEPS, 1000 + seed);
    let t = Clock::start();
    let mut step_scans = 0;
    for a in actions {
        step_scans += sim.step(a).scans;
    }
    let step_s = t.seconds();
    std::hint::black_box(sim.observed_map());
    let episode_s = build_s + t_ep2.seconds();
    Ok(Totals {
        scans: SCAN_POSES,
        scan_s,
        cast_s,
        steps: STEPS,
        step_scans,
        step_s,
        episode_s,
        episodes: 1,
    })
}
