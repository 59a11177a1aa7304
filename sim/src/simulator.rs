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

    /// The true laser scan at `pose` (no noise, glass opaque, no map update).
    pub fn laser_scan(&self, pose: &Pose2) -> Scan {
        let n = self.beam_offsets.len();
        let mut scan = Scan {
            angles: Vec::with_capacity(n),
            ranges: Vec::with_capacity(n),
            hits: Vec::with_capacity(n),
        };
        let res = self.world.meta().resolution;
        let fresh;
        let dirs = match self.dirs.find(pose.yaw) {
            Some(d) => d,
            None => {
                fresh = directions(pose.yaw, &self.beam_offsets);
                &fresh
            }
        };
        let (col, row) = self.pixel_of(pose);
        for (k, &a) in self.beam_offsets.iter().enumerate() {
            let [s, c] = dirs[k];
            let (r, hit) = match self.world.engine() {
                Engine::Exact => {
                    match self
                        .world
                        .index()
                        .cast([pose.x, pose.y], [c, s], 0.0, self.range, |_| false)
                    {
                        Some(h) => (h.t, true),
                        None => (self.range, false),
                    }
                }
                Engine::Pseudoslam => match self.pixel_beam(col, row, s, c) {
                    (last, true) => (last as f64 * res, true),
                    (_, false) => (self.range, false),
                },
            };
            scan.angles.push(-a);
            scan.ranges.push(r);
            scan.hits.push(hit);
        }
        scan
    }

    fn pixel_of(&self, pose: &Pose2) -> (f64, f64) {
        let (gx, gy) = self.world.meta().world_to_grid(pose.x, pose.y);
        (gx - 0.5, gy - 0.5)
    }

    /// PseudoSLAM beam with direction (sin φ, cos φ) = (s, c): samples at integer radii,
    /// rounded; returns the index of the last sample and whether it is an obstacle (an
    /// obstacle at r = 0 counts as none, as in the original's argmax).
    fn pixel_beam(&self, col: f64, row: f64, s: f64, c: f64) -> (usize, bool) {
        match &self.pix {
            Some(p) if p.in_zone(col, row, self.range_px) => p.cast(col, row, s, c, self.range_px),
            _ => grid_beam_checked(&self.world, col, row, s, c, self.range_px),
        }
    }

    /// One scan at the current poses into both maps.
    fn scan(&mut self) {
        match self.world.engine() {
            Engine::Exact => self.scan_exact(),
            Engine::Pseudoslam => self.scan_grid(),
        }
    }

    /// The pose the erroneous map registers this scan with: the drifting estimate, plus
    /// PseudoSLAM's independent per-scan registration error.
    fn scan_pose(&mut self) -> Pose2 {
        let p = &self.params;
        if p.pseudo_reg_linear_px == 0.0 && p.pseudo_reg_angular == 0.0 {
            return self.est_pose;
        }
        let res = self.world.meta().resolution;
        let ex = normal(&mut self.rng) * p.pseudo_reg_linear_px * res;
        let ey = normal(&mut self.rng) * p.pseudo_reg_linear_px * res;
        let et = normal(&mut self.rng) * p.pseudo_reg_angular;
        self.est_pose.compose(&Pose2::new(ex, ey, et))
    }

    fn beam_shift(&mut self) -> f64 {
        let s = self.params.pseudo_beam_sigma_px;
        if s == 0.0 {
            0.0
        } else {
            (normal(&mut self.rng) * s).round_ties_even()
        }
    }

    fn scan_exact(&mut self) {
        let mut ends = std::mem::take(&mut self.scratch_ends);
        let mut hits = std::mem::take(&mut self.scratch_hits);
        let mut err_ends = std::mem::take(&mut self.scratch_err_ends);
        let mut err_hits = std::mem::take(&mut self.scratch_err_hits);
        ends.clear();
        hits.clear();
        err_ends.clear();
        err_hits.clear();
        let t = self.true_pose;
        let with_err = self.err_map.is_some() || !self.params.is_error_free();
        let sp = if with_err { self.scan_pose() } else { t };
        let res = self.world.meta().resolution;
        let mut err_origins_shift = std::mem::take(&mut self.scratch_shifts);
        err_origins_shift.clear();
        let dir_j = self.dirs.index(t.yaw, &self.beam_offsets);
        for k in 0..self.beam_offsets.len() {
            let [sin_phi, cos_phi] = self.dirs.table(dir_j)[k];
            let d = [cos_phi, sin_phi];
            let first = self
                .world
                .index()
                .cast([t.x, t.y], d, 0.0, self.range, |_| false);
            let (r, hit) = first.map_or((self.range, false), |h| (h.t, true));
            ends.push([t.x + d[0] * r, t.y + d[1] * r]);
            hits.push(hit);
            if !with_err {
                continue;
            }
            // Accidental observations: glass transmits near-normal beams.
            let (mut er, mut ehit) = (r, hit);
            let mut cur = first;
            let mut passes = 0;
            while let Some(h) = cur {
                if passes >= 8 || !self.transmits(h, [t.x, t.y], d) {
                    break;
                }
                passes += 1;
                let seg = h.segment;
                cur = self
                    .world
                    .index()
                    .cast([t.x, t.y], d, h.t, self.range, |j| j == seg);
                (er, ehit) = cur.map_or((self.range, false), |h| (h.t, true));
            }
            if let Some(pt) = first_walker_hit(
                &self.walkers,
                self.params.people_radius_m,
                self.steps as f64 * ACTION_S,
                [t.x, t.y],
                d,
                er,
            ) {
                (er, ehit) = (pt, true);
            }
            let Some((mr, mhit)) = self.params.measure(er, ehit, self.range, &mut self.rng) else {
                continue;
            };
            let (bx, by) = self.beam_local[k];
            let (lx, ly) = (by * mr, bx * mr);
            let e = sp.transform(lx, ly);
            let shift = self.beam_shift() * res;
            err_origins_shift.push(shift);
            err_ends.push([e.0 + shift, e.1 + shift]);
            err_hits.push(mhit);
        }
        if with_err {
            self.ensure_err_map();
        }
        let plan_free = self.world.plan_free();
        self.ef_map.insert_scan([t.x, t.y], &ends, &hits, plan_free);
        if with_err && let Some(m) = self.err_map.as_mut() {
            {
                if err_origins_shift.iter().all(|&s| s == 0.0) {
                    m.insert_scan([sp.x, sp.y], &err_ends, &err_hits, plan_free);
                } else {
                    // Per-beam diagonal offsets move the beam's origin too.
                    m.begin_scan();
                    for (k, e) in err_ends.iter().enumerate() {
                        let s = err_origins_shift[k];
                        insert_single(m, [sp.x + s, sp.y + s], *e, err_hits[k], plan_free);
                    }
                }
            }
        }
        self.scratch_ends = ends;
        self.scratch_hits = hits;
        self.scratch_err_ends = err_ends;
        self.scratch_err_hits = err_hits;
        self.scratch_shifts = err_origins_shift;
    }

    /// Does the beam from `o` along `d` pass the segment of `h`: an open door, or glass near
    /// normal incidence with the episode's pass probability?
    fn transmits(&mut self, h: RayHit, o: [f64; 2], d: [f64; 2]) -> bool {
        let s = self.world.segments()[h.segment];
        let p = [o[0] + d[0] * h.t, o[1] + d[1] * h.t];
        if in_opening(&self.doors, h.segment, &s, p) {
            return true;
        }
        if !self.glass[h.segment] || self.params.glass_pass_prob == 0.0 {
            return false;
        }
        let (ex, ey) = (s.b[0] - s.a[0], s.b[1] - s.a[1]);
        let cos_inc = (d[0] * ey - d[1] * ex).abs() / ex.hypot(ey);
        cos_inc >= self.params.glass_cos_incidence
            && self.rng.random_bool(self.params.glass_pass_prob)
    }

    fn scan_grid(&mut self) {
        let mut samples = std::mem::take(&mut self.scratch_samples);
        let t = self.true_pose;
        let (col, row) = self.pixel_of(&t);
        let with_err = self.err_map.is_some() || !self.params.is_error_free();
        let sp = if with_err { self.scan_pose() } else { t };
        // true → estimated frame, applied to cell centres
        let est_from_true = sp.compose(&t.inverse());
        let identity = sp == t;
        let meta = *self.world.meta();
        let plan_free = self.world.plan_free();
        self.ef_map.begin_scan();
        if let Some(m) = self.err_map.as_mut() {
            m.begin_scan();
        }
        let log_odds = self.cfg.map.update == crate::config::MapUpdate::LogOdds;
        let dir_j = self.dirs.index(t.yaw, &self.beam_offsets);
        let in_zone = self
            .pix
            .as_ref()
            .is_some_and(|p| p.in_zone(col, row, self.range_px));
        // Seen free cells around the robot: fast-path beams start walking beyond them.
        let first = match &self.pix {
            Some(p) if in_zone && !log_odds => p.first_sample(col, row, self.range_px),
            _ => 0,
        };
        let mut memo = self.memo.begin(
            col,
            row,
            dir_j,
            self.dirs.yaw(dir_j),
            self.dirs.table(dir_j),
        );
        for k in 0..self.beam_offsets.len() {
            let [s, c] = self.dirs.table(dir_j)[k];
            // The per-beam offset is drawn before the beam is cast (casting draws nothing, so
            // the random stream is the original order).
            let shift = if with_err && self.params.pseudo_beam_sigma_px != 0.0 {
                round_half_even(normal(&mut self.rng) * self.params.pseudo_beam_sigma_px) as i64
            } else {
                0
            };
            let err_beam = with_err && (self.err_map.is_some() || shift != 0 || !identity);
            if !err_beam
                && !log_odds
                && in_zone
                && let Some(pix) = self.pix.as_mut()
            {
                // Only the error-free overwrite map takes this beam: cast and write in one pass,
                // skipping cells it has already seen (they hold the same ground truth), or skip
                // it whole when this position already cast the same direction.
                if let Some((ids, done, stamp)) = memo.as_mut() {
                    let id = ids[k] as usize;
                    if done[id] == *stamp {
                        continue;
                    }
                    done[id] = *stamp;
                }
                let ef = &mut self.ef_map;
                pix.cast_and_mark(col, row, s, c, first, self.range_px, |ix, iy, occ| {
                    ef.observe(ix, iy, occ, plan_free)
                });
                continue;
            }
            let (last, hit) = match &self.pix {
                Some(p) if in_zone => p.cast(col, row, s, c, self.range_px),
                _ => grid_beam_checked(&self.world, col, row, s, c, self.range_px),
            };
            samples.clear();
            for r in 0..=last {
                let rf = r as f64;
                let ix = round_half_even(col + c * rf) as i64;
                let iy = round_half_even(row + s * rf) as i64;
                samples.push((ix, iy, hit && r == last));
            }
            // The written value is the ground truth of the sample (PseudoSLAM writes world[true]).
            // Erroneous map first: it is cloned from the error-free map the first time the two
            // observations differ (before this beam enters the error-free map).
            if with_err {
                if self.err_map.is_none() && (shift != 0 || !identity) {
                    let mut m = self.ef_map.clone();
                    m.begin_scan();
                    self.err_map = Some(m);
                }
                if let Some(m) = self.err_map.as_mut() {
                    for &(ix, iy, _) in &samples {
                        let occ = self.world.is_occupied_cell(ix, iy);
                        let (mut ex, mut ey) = (ix + shift, iy + shift);
                        if !identity {
                            let (cx, cy) = meta.cell_center_f(ex as f64, ey as f64);
                            let (wx, wy) = est_from_true.transform(cx, cy);
                            let (gx, gy) = meta.world_to_grid(wx, wy);
                            // Nearest cell centre, as the original rounds pixel coordinates.
                            ex = round_half_even(gx - 0.5) as i64;
                            ey = round_half_even(gy - 0.5) as i64;
                        }
                        m.observe(ex, ey, occ, plan_free);
                    }
                }
            }
            if log_odds {
                for &(ix, iy, _) in samples.iter().filter(|s| s.2) {
                    self.ef_map.observe(ix, iy, true, plan_free);
                }
            }
            for &(ix, iy, _) in &samples {
                self.ef_map
                    .observe(ix, iy, self.world.is_occupied_cell(ix, iy), plan_free);
            }
        }
        self.scratch_samples = samples;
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

/// [`Simulator::pixel_beam`] with bounds tests, for positions outside the padded zone.
fn grid_beam_checked(
    world: &World,
    col: f64,
    row: f64,
    s: f64,
    c: f64,
    range_px: usize,
) -> (usize, bool) {
    for r in 0..=range_px {
        let rf = r as f64;
        let ix = round_half_even(col + c * rf) as i64;
        let iy = round_half_even(row + s * rf) as i64;
        if world.meta().checked(ix, iy).is_none() {
            return (r.saturating_sub(1), false);
        }
        if r > 0 && world.is_occupied_cell(ix, iy) {
            return (r, true);
        }
    }
    (range_px, false)
}

/// One beam as its own ray (used when beams have different origins).
fn insert_single(m: &mut MapBuilder, o: [f64; 2], e: [f64; 2], hit: bool, plan_free: &[bool]) {
    let meta = *m.meta();
    let g = |p: [f64; 2]| {
        (
            (p[0] - meta.origin.x) / meta.resolution,
            (p[1] - meta.origin.y) / meta.resolution,
        )
    };
    let (go, ge) = (g(o), g(e));
    let end = (ge.0.floor() as i64, ge.1.floor() as i64);
    if hit {
        m.observe(end.0, end.1, true, plan_free);
    }
    for c in ogm::ray_cells(go.0, go.1, ge.0, ge.1) {
        if hit && c == end {
            break;
        }
        m.observe(c.0, c.1, false, plan_free);
    }
}

/// Continuous-cell helpers the simulator needs on [`ogm::GridMeta`].
trait MetaExt {
    fn cell_center_f(&self, ix: f64, iy: f64) -> (f64, f64);
}

impl MetaExt for ogm::GridMeta {
    fn cell_center_f(&self, ix: f64, iy: f64) -> (f64, f64) {
        self.origin
            .transform((ix + 0.5) * self.resolution, (iy + 0.5) * self.resolution)
    }
}
