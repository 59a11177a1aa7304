//! The simulator: robot motion, laser scans, error models and the three maps of one episode.

use ogm::{Pose2, TrinaryGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::config::{Engine, SimConfig};
use crate::doors::{DoorOpening, draw_doors, in_opening};
use crate::error_models::{ErrorEvent, ErrorParams, normal};
use crate::mapping::MapBuilder;
use crate::people::{ACTION_S, Walker, draw_walkers, first_walker_hit};
use crate::pixel::{BeamMemo, DirCache, PixelGrid, directions, round_half_even};
use crate::segments::RayHit;
use crate::world::World;

mod laser;

/// The discrete actions of PseudoSLAM's gym env. `Left` turns counter-clockwise in our y-up
/// frame (PseudoSLAM's "left" is counter-clockwise in its y-down image, i.e. our `Right`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Action {
    Forward,
    Left,
    Right,
}

impl Action {
    pub const ALL: [Action; 3] = [Action::Forward, Action::Left, Action::Right];

    /// Parse `F`/`L`/`R` (any case) or `forward`/`left`/`right`.
    pub fn parse(s: &str) -> Option<Action> {
        match s.trim().to_ascii_lowercase().as_str() {
            "f" | "forward" => Some(Action::Forward),
            "l" | "left" => Some(Action::Left),
            "r" | "right" => Some(Action::Right),
            _ => None,
        }
    }
}

/// `n` uniformly random actions from `seed` (the random policy of PseudoSLAM's benchmarks).
pub fn random_actions(n: usize, seed: u64) -> Vec<Action> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xac71_0a5e);
    (0..n)
        .map(|_| Action::ALL[rng.random_range(0..3)])
        .collect()
}

/// What one action did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// The robot's pose changed.
    pub moved: bool,
    /// A sub-step would have collided; the robot stays at its last collision-free sub-pose.
    pub blocked: bool,
    /// Laser scans taken (one per completed sub-step).
    pub scans: usize,
    /// Cells observed for the first time in the error-free map (true poses, no noise).
    pub newly_observed_cells: usize,
    /// Of those, cells inside the plan's free space (the exploration reward, in cells).
    pub newly_observed_plan_cells: usize,
    /// Coverage after the action (see [`Simulator::coverage`]).
    pub coverage: f64,
}

/// One laser scan: beam angles relative to the heading, true ranges (m) and hit flags.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scan {
    pub angles: Vec<f64>,
    pub ranges: Vec<f64>,
    pub hits: Vec<bool>,
}

/// A pose sample of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Number of actions completed when this sub-pose was reached.
    pub step: usize,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

pub struct Simulator {
    world: World,
    cfg: SimConfig,
    rng: ChaCha8Rng,
    params: ErrorParams,
    glass: Vec<bool>,
    /// Open doors and walkers of this episode (accidental observations).
    doors: Vec<DoorOpening>,
    walkers: Vec<Walker>,
    true_pose: Pose2,
    est_pose: Pose2,
    est_is_true: bool,
    ef_map: MapBuilder,
    /// `None` while the episode is error-free: the erroneous map is then the error-free map.
    err_map: Option<MapBuilder>,
    traj_true: Vec<TrajectoryPoint>,
    traj_est: Vec<TrajectoryPoint>,
    events: Vec<ErrorEvent>,
    steps: usize,
    crashed: bool,
    /// PseudoSLAM beam offsets `a_k = -fov/2 + k·res`; beam k points at `yaw - a_k`.
    beam_offsets: Vec<f64>,
    range: f64,
    range_px: usize,
    radius: f64,
    step_len: f64,
    substep_len: f64,
    scratch_ends: Vec<[f64; 2]>,
    scratch_hits: Vec<bool>,
    scratch_err_ends: Vec<[f64; 2]>,
    scratch_err_hits: Vec<bool>,
    scratch_samples: Vec<(i64, i64, bool)>,
    scratch_shifts: Vec<f64>,
    /// Pixel engine: the padded byte ground truth (and the error-free map's SEEN marks).
    pix: Option<PixelGrid>,
    /// Beam directions per heading (both engines).
    dirs: DirCache,
    /// Pixel engine: beams already in the error-free map from the current position.
    memo: BeamMemo,
    /// `(-a_k).sin_cos()`: beam k in the robot frame (exact engine's erroneous beams).
    beam_local: Vec<(f64, f64)>,
}

impl Simulator {
    /// A simulator on `world`; `seed` drives the start poses, error draws and noise of every
    /// episode (episode k after k resets). Starts the first episode.
    pub fn new(world: World, cfg: &SimConfig, seed: u64) -> Result<Simulator, SimError> {
        cfg.validate()?;
        let deg = std::f64::consts::PI / 180.0;
        let fov = deg * cfg.laser.fov_deg;
        let res = deg * cfg.laser.resolution_deg;
        // NumPy arange(-fov/2, fov/2, res): ceil((stop - start) / step) values.
        let n = (((fov * 0.5) - (-fov * 0.5)) / res - 1e-9).ceil().max(1.0) as usize;
        let beam_offsets: Vec<f64> = (0..n).map(|k| -fov * 0.5 + k as f64 * res).collect();
        let (range, radius, step_len, substep_len, range_px) = match cfg.engine {
            Engine::Exact => (
                cfg.laser.range_m,
                cfg.robot.radius_m,
                cfg.robot.step_m,
                cfg.robot.substep_m,
                (cfg.laser.range_m / cfg.resolution_m).round() as usize,
            ),
            Engine::Pseudoslam => {
                // PseudoSLAM rounds every length to whole pixels (np.round, half to even).
                let m2p = cfg.meter2pixel();
                let px = |m: f64| (m * m2p).round_ties_even();
                (
                    px(cfg.laser.range_m) / m2p,
                    px(cfg.robot.radius_m) / m2p,
                    px(cfg.robot.step_m) / m2p,
                    px(cfg.robot.substep_m) / m2p,
                    px(cfg.laser.range_m) as usize,
                )
            }
        };
        let meta = *world.meta();
        let pix = (cfg.engine == Engine::Pseudoslam)
            .then(|| PixelGrid::new(&world, range_px))
            .flatten();
        let beam_local = beam_offsets.iter().map(|a| (-a).sin_cos()).collect();
        let mut sim = Simulator {
            ef_map: MapBuilder::new(meta, &cfg.map),
            err_map: None,
            glass: vec![false; world.segments().len()],
            doors: Vec::new(),
            walkers: Vec::new(),
            world,
            cfg: cfg.clone(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            params: ErrorParams::default(),
            true_pose: Pose2::default(),
            est_pose: Pose2::default(),
            est_is_true: true,
            traj_true: Vec::new(),
            traj_est: Vec::new(),
            events: Vec::new(),
            steps: 0,
            crashed: false,
            beam_offsets,
            range,
            range_px,
            radius,
            step_len,
            substep_len,
            scratch_ends: Vec::new(),
            scratch_hits: Vec::new(),
            scratch_err_ends: Vec::new(),
            scratch_err_hits: Vec::new(),
            scratch_samples: Vec::new(),
            scratch_shifts: Vec::new(),
            pix,
            dirs: DirCache::default(),
            memo: BeamMemo::default(),
            beam_local,
        };
        sim.reset()?;
        Ok(sim)
    }

    /// Start a new episode: new error parameters, start pose and empty maps, then one scan.
    pub fn reset(&mut self) -> Result<(), SimError> {
        self.params = ErrorParams::draw(&self.cfg.errors, &mut self.rng);
        let p = &self.params;
        self.glass = self
            .world
            .segments()
            .iter()
            .map(|s| {
                s.wall
                    && s.length() >= p.glass_min_length_m
                    && p.glass_fraction > 0.0
                    && self.rng.random_bool(p.glass_fraction)
            })
            .collect();
        self.doors = draw_doors(
            self.world.segments(),
            &self.glass,
            p.open_doors,
            p.door_width_m,
            &mut self.rng,
        );
        self.walkers = draw_walkers(
            &self.world,
            p.people,
            p.people_speed_mps,
            p.people_radius_m,
            &mut self.rng,
        );
        let start = self.start_pose()?;
        self.true_pose = start;
        self.est_pose = start;
        self.est_is_true = true;
        self.clear_error_free_map();
        self.err_map = if self.params.is_error_free() || self.cfg.engine == Engine::Pseudoslam {
            None
        } else {
            let mut m = self
                .err_map
                .take()
                .unwrap_or_else(|| MapBuilder::new(*self.world.meta(), &self.cfg.map));
            m.clear();
            Some(m)
        };
        self.begin_episode();
        Ok(())
    }

    /// The part of a reset shared by [`Self::reset`] and [`Self::reset_to`], once the pose and
    /// maps are set: empty trajectories and counters, then the first pose and scan.
    fn begin_episode(&mut self) {
        self.traj_true.clear();
        self.traj_est.clear();
        self.events.clear();
        self.steps = 0;
        self.crashed = false;
        self.record();
        self.scan();
    }

    fn clear_error_free_map(&mut self) {
        self.ef_map.clear();
        if let Some(p) = self.pix.as_mut() {
            p.clear_seen();
        }
        self.memo.invalidate();
    }

    fn start_pose(&mut self) -> Result<Pose2, SimError> {
        let s = &self.cfg.start;
        let deg = std::f64::consts::PI / 180.0;
        if !s.random {
            let pose = match self.cfg.engine {
                Engine::Exact => Pose2::new(s.x_m, s.y_m, ogm::wrap_angle(s.yaw_deg * deg)),
                Engine::Pseudoslam => {
                    // PseudoSLAM: relative to the grid centre, y towards smaller rows, stored in
                    // an integer array (truncation, heading included).
                    let m = self.world.meta();
                    let m2p = self.cfg.meter2pixel();
                    let row = (m.height as f64 * 0.5 - s.y_m * m2p).trunc();
                    let col = (m.width as f64 * 0.5 + s.x_m * m2p).trunc();
                    let theta = (s.yaw_deg * deg).trunc();
                    self.pixel_pose(row, col, theta)
                }
            };
            if !self.world.collides([pose.x, pose.y], self.radius) {
                return Ok(pose);
            }
            if self.cfg.engine == Engine::Exact {
                return Err(SimError::BadStart {
                    plan: self.world.plan_id().to_string(),
                    x: s.x_m,
                    y: s.y_m,
                });
            }
            // PseudoSLAM falls back to a random pose when the configured one collides.
        }
        self.world
            .sample_free_pose(&mut self.rng, self.radius, s.clearance_m)
    }

    /// World pose of a PseudoSLAM pixel pose `[row, col, θ]` (θ counter-clockwise in the y-down
    /// image, so our yaw is −θ).
    pub fn pixel_pose(&self, row: f64, col: f64, theta: f64) -> Pose2 {
        let m = self.world.meta();
        Pose2::new(
            m.origin.x + (col + 0.5) * m.resolution,
            m.origin.y + (row + 0.5) * m.resolution,
            -theta,
        )
    }

    /// Put the robot at `pose` (true and estimated), clear the maps and take one scan — for
    /// replays and scripted tests. Fails if the pose collides.
    pub fn reset_to(&mut self, pose: Pose2) -> Result<(), SimError> {
        if self.world.collides([pose.x, pose.y], self.radius) {
            return Err(SimError::BadStart {
                plan: self.world.plan_id().to_string(),
                x: pose.x,
                y: pose.y,
            });
        }
        self.true_pose = pose;
        self.est_pose = pose;
        self.est_is_true = true;
        self.clear_error_free_map();
        if let Some(m) = self.err_map.as_mut() {
            m.clear();
        }
        self.begin_episode();
        Ok(())
    }

    /// Teleport the robot (true and estimated pose) to `pose` and take one scan into the maps,
    /// without motion, collision check or trajectory entry — for benchmarks and scripted views.
    pub fn scan_from(&mut self, pose: Pose2) {
        self.true_pose = pose;
        self.est_pose = pose;
        self.scan();
    }

    fn record(&mut self) {
        let p = |q: &Pose2, step| TrajectoryPoint {
            step,
            x: q.x,
            y: q.y,
            yaw: q.yaw,
        };
        self.traj_true.push(p(&self.true_pose, self.steps));
        self.traj_est.push(p(&self.est_pose, self.steps));
    }

    /// Apply one discrete action (PseudoSLAM semantics: cut into sub-steps of at most
    /// `substep_m` / `substep_deg`, each collision-checked and followed by a scan; a blocked
    /// sub-step ends the action where the robot is).
    pub fn step(&mut self, action: Action) -> StepResult {
        let before = (self.ef_map.n_observed(), self.ef_map.n_observed_plan());
        self.steps += 1;
        self.maybe_jump();
        let deg = std::f64::consts::PI / 180.0;
        let (dv, dyaw) = match action {
            Action::Forward => (self.step_len, 0.0),
            Action::Left => (0.0, deg * self.cfg.robot.turn_deg),
            Action::Right => (0.0, -(deg * self.cfg.robot.turn_deg)),
        };
        let n = (dv.abs() / self.substep_len).max(dyaw.abs() / (deg * self.cfg.robot.substep_deg));
        let mut step = if n > 0.0 { dv / n } else { 0.0 };
        let mut total = 0.0;
        let mut i = 0usize;
        let mut res = StepResult::default();
        while (i as f64) < n {
            let a = self.true_pose.yaw + dyaw / n;
            let yaw = a.sin().atan2(a.cos());
            let remain = dv - total;
            if 0.0 < remain && remain < step {
                step = remain;
            }
            let target = Pose2::new(
                self.true_pose.x + yaw.cos() * step,
                self.true_pose.y + yaw.sin() * step,
                yaw,
            );
            if self.world.collides([target.x, target.y], self.radius) {
                res.blocked = true;
                self.crashed = true;
                break;
            }
            self.advance(target);
            res.moved = true;
            res.scans += 1;
            i += 1;
            total += self.substep_len;
        }
        self.finish(res, before)
    }

    /// Continuous motion to `target` (for given trajectories): a straight line with linear yaw
    /// interpolation, cut into sub-steps like [`Self::step`]; stops at the first collision.
    pub fn move_to(&mut self, target: Pose2) -> StepResult {
        let before = (self.ef_map.n_observed(), self.ef_map.n_observed_plan());
        self.steps += 1;
        self.maybe_jump();
        let start = self.true_pose;
        let dist = (target.x - start.x).hypot(target.y - start.y);
        let dyaw = ogm::wrap_angle(target.yaw - start.yaw);
        let deg = std::f64::consts::PI / 180.0;
        let n = (dist / self.substep_len)
            .max(dyaw.abs() / (deg * self.cfg.robot.substep_deg))
            .ceil()
            .max(1.0) as usize;
        let mut res = StepResult::default();
        for k in 1..=n {
            let f = k as f64 / n as f64;
            let p = Pose2::new(
                start.x + f * (target.x - start.x),
                start.y + f * (target.y - start.y),
                ogm::wrap_angle(start.yaw + f * dyaw),
            );
            if self.world.collides([p.x, p.y], self.radius) {
                res.blocked = true;
                self.crashed = true;
                break;
            }
            self.advance(p);
            res.moved = true;
            res.scans += 1;
        }
        self.finish(res, before)
    }

    fn finish(&mut self, mut res: StepResult, before: (usize, usize)) -> StepResult {
        res.newly_observed_cells = self.ef_map.n_observed() - before.0;
        res.newly_observed_plan_cells = self.ef_map.n_observed_plan() - before.1;
        res.coverage = self.coverage();
        res
    }

    /// Angular offsets: a scan-matching failure rotates the estimate about the robot.
    fn maybe_jump(&mut self) {
        let p = &self.params;
        if p.jump_prob > 0.0 && self.rng.random_bool(p.jump_prob) {
            let mag = if p.jump_max > p.jump_min {
                self.rng.random_range(p.jump_min..=p.jump_max)
            } else {
                p.jump_min
            };
            let sign = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            self.inject_heading_jump(sign * mag);
        }
    }

    /// Rotate the estimated heading by `angle` (rad) now: every later scan is mapped rotated by
    /// `angle` about the robot. Used by the heading error model; public for scripted failures.
    pub fn inject_heading_jump(&mut self, angle: f64) {
        self.est_pose.yaw = ogm::wrap_angle(self.est_pose.yaw + angle);
        self.est_is_true = false;
        self.events.push(ErrorEvent {
            step: self.steps,
            kind: "heading_jump".into(),
            value: angle,
        });
        self.ensure_err_map();
    }

    fn ensure_err_map(&mut self) {
        if self.err_map.is_none() {
            // Diverging from the error-free map now: start from a copy of it.
            self.err_map = Some(self.ef_map.clone());
        }
    }

    /// Move the true pose to `target` (collision-free), integrate odometry, scan.
    fn advance(&mut self, target: Pose2) {
        let delta = self.true_pose.inverse().compose(&target);
        if self.est_is_true && !self.params.has_odometry_error() {
            // Error-free so far: keep the estimate bit-identical to the truth.
            self.est_pose = target;
        } else {
            let measured = self.params.odometry(&delta, &mut self.rng);
            self.est_pose = self.est_pose.compose(&measured);
            self.est_is_true = false;
        }
        self.true_pose = target;
        self.record();
        self.scan();
    }

    // ----- accessors -----

    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
    pub fn true_pose(&self) -> Pose2 {
        self.true_pose
    }
    /// The pose the SLAM map is built with (drifts from the true pose under the error models).
    pub fn estimated_pose(&self) -> Pose2 {
        self.est_pose
    }
    pub fn error_params(&self) -> &ErrorParams {
        &self.params
    }
    pub fn error_events(&self) -> &[ErrorEvent] {
        &self.events
    }
    /// The open doors of this episode.
    pub fn open_doors(&self) -> &[DoorOpening] {
        &self.doors
    }
    /// The people walking through this episode.
    pub fn walkers(&self) -> &[Walker] {
        &self.walkers
    }
    /// Which segments of [`World::segments`] are glass this episode.
    pub fn glass_segments(&self) -> &[bool] {
        &self.glass
    }
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// A sub-step has collided since the last reset (PseudoSLAM's `robotCrashed_flag`).
    pub fn crashed(&self) -> bool {
        self.crashed
    }
    pub fn trajectory_true(&self) -> &[TrajectoryPoint] {
        &self.traj_true
    }
    pub fn trajectory_estimated(&self) -> &[TrajectoryPoint] {
        &self.traj_est
    }
    pub fn n_beams(&self) -> usize {
        self.beam_offsets.len()
    }

    /// Fraction of the plan's free cells observed so far (error-free map), kept as a counter.
    pub fn coverage(&self) -> f64 {
        self.ef_map.n_observed_plan() as f64 / self.world.n_plan_free().max(1) as f64
    }

    /// The erroneous SLAM map as it stands (kept current step by step; no copy).
    pub fn observed_grid(&self) -> &TrinaryGrid {
        self.observed_builder().trinary()
    }
    /// The erroneous SLAM map (estimated poses, all error models), trinary.
    pub fn observed_map(&self) -> TrinaryGrid {
        self.err_map.as_ref().unwrap_or(&self.ef_map).to_trinary()
    }
    /// The map built with true poses and no noise or glass, trinary.
    pub fn error_free_map(&self) -> TrinaryGrid {
        self.ef_map.to_trinary()
    }
    /// The complete clean map of the plan, same frame and size.
    pub fn clean_map(&self) -> TrinaryGrid {
        self.world.clean_map()
    }
    pub fn observed_builder(&self) -> &MapBuilder {
        self.err_map.as_ref().unwrap_or(&self.ef_map)
    }
    pub fn error_free_builder(&self) -> &MapBuilder {
        &self.ef_map
    }
}
