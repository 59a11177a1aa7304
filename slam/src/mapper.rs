//! The 2-D mapper (Cartographer's design, compact): motion filter → scan-to-submap matching
//! (correlative search + grid refinement, odometry increments as the guess) → two active
//! submaps → loop closure by branch and bound against finished submaps → sparse pose graph
//! (submap and node poses; intra-submap, consecutive-node and Huber-robust loop edges) → the
//! map re-rendered from optimised poses.
use std::path::Path;

use ogm::{LogOddsGrid, LogOddsParams, Pose2, Thresholds, wrap_angle};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::bnb::{BnbParams, PrecomputedGrids, match_bnb};
use crate::bundle::{GlobalRefinement, RefinementStats, refine_poses};
use crate::matcher::{CorrelativeParams, RefineParams, correlative_match, refine};
use crate::posegraph::{Edge, PoseGraph, diagonal_information};
use crate::submap::{ScanPoints, Submap, insert_points, meta_covering, voxel_filter};
use crate::{LaserScan, Trajectory};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionFilter {
    pub max_time_seconds: f64,
    pub max_distance_meters: f64,
    pub max_angle_radians: f64,
}

impl Default for MotionFilter {
    fn default() -> Self {
        MotionFilter {
            max_time_seconds: 5.0,
            max_distance_meters: 0.2,
            max_angle_radians: 1f64.to_radians(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopClosure {
    pub enabled: bool,
    pub min_score: f64,
    /// Only node–submap pairs closer than this (metres, current global estimate) are searched.
    pub max_constraint_distance: f64,
    /// Fraction of eligible node–submap pairs searched (seeded).
    pub sampling_ratio: f64,
    pub search: BnbParams,
    pub refine: RefineParams,
    pub translation_weight: f64,
    pub rotation_weight: f64,
    pub huber_scale: f64,
}

impl Default for LoopClosure {
    fn default() -> Self {
        LoopClosure {
            enabled: true,
            min_score: 0.55,
            max_constraint_distance: 15.0,
            sampling_ratio: 0.3,
            search: BnbParams::default(),
            refine: RefineParams {
                occupied_space_weight: 20.0,
                translation_weight: 10.0,
                rotation_weight: 1.0,
                max_iterations: 10,
            },
            translation_weight: 1.1e4,
            rotation_weight: 1e5,
            huber_scale: 10.0,
        }
    }
}

/// Every knob of the mapper; defaults are Cartographer 2-D's where it has one (see the README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapperConfig {
    pub resolution: f64,
    pub min_range: f64,
    /// Returns beyond this are treated as "no return".
    pub max_range: f64,
    /// No-return beams clear free space up to this length (Cartographer's
    /// `missing_data_ray_length`); 0 disables.
    pub max_free_ray: f64,
    /// Voxel size of the points used for matching (the grid gets every return).
    pub voxel_filter_size: f64,
    pub hit_probability: f64,
    pub miss_probability: f64,
    pub min_probability: f64,
    pub max_probability: f64,
    /// Miss probability of the final rendered map only (submaps keep `miss_probability`):
    /// with Cartographer's 0.49 a cell needs 36 misses to export as free, which sparse logs
    /// never reach; 0.4 (RTAB-Map, Hector) needs 4.
    pub render_miss_probability: f64,
    pub motion_filter: MotionFilter,
    /// Scans per submap before the next one starts (each submap ends with twice this many).
    pub num_range_data: usize,
    pub use_correlative_matching: bool,
    pub correlative: CorrelativeParams,
    /// A correlative match scoring below this (mean probability of the hits) is searched
    /// again with the wide window: on in-place turns the odometry heading can be off by more
    /// than the normal window, and the true pose then lies outside it. 0 disables.
    pub rescue_min_score: f64,
    /// The wide window of that second search.
    pub rescue: CorrelativeParams,
    /// Score ratio a weak match must reach: the wide result over the normal one to replace it,
    /// and the normal one over the odometry guess to move away from the guess.
    pub rescue_min_gain: f64,
    pub refine: RefineParams,
    pub loop_closure: LoopClosure,
    pub optimize_every_n_nodes: usize,
    pub intra_translation_weight: f64,
    pub intra_rotation_weight: f64,
    pub local_translation_weight: f64,
    pub local_rotation_weight: f64,
    pub optimization_iterations: usize,
    pub final_optimization_iterations: usize,
    /// Scan-to-map re-matching of every scan after the final optimisation (off by default).
    pub global_refinement: GlobalRefinement,
    /// Trinary export thresholds.
    pub occupied_threshold: f64,
    pub free_threshold: f64,
    pub seed: u64,
    /// Noise model used to fake odometry from corrected poses (`ganslam map --add-odometry-noise`).
    pub odometry_noise: crate::OdometryNoise,
    /// Free text, ignored.
    pub comment: String,
}

impl Default for MapperConfig {
    fn default() -> Self {
        MapperConfig {
            resolution: 0.05,
            min_range: 0.0,
            max_range: 30.0,
            max_free_ray: 5.0,
            voxel_filter_size: 0.025,
            hit_probability: 0.55,
            miss_probability: 0.49,
            min_probability: 0.1,
            max_probability: 0.9,
            render_miss_probability: 0.4,
            motion_filter: MotionFilter::default(),
            num_range_data: 90,
            use_correlative_matching: true,
            correlative: CorrelativeParams::default(),
            rescue_min_score: 0.0,
            rescue: CorrelativeParams {
                linear_search_window: 0.3,
                angular_search_window: 60f64.to_radians(),
                ..CorrelativeParams::default()
            },
            rescue_min_gain: 1.1,
            refine: RefineParams::default(),
            loop_closure: LoopClosure::default(),
            optimize_every_n_nodes: 90,
            intra_translation_weight: 5e2,
            intra_rotation_weight: 1.6e3,
            local_translation_weight: 1e5,
            local_rotation_weight: 1e5,
            optimization_iterations: 10,
            final_optimization_iterations: 50,
            global_refinement: GlobalRefinement::default(),
            occupied_threshold: 0.65,
            free_threshold: 0.196,
            seed: 0,
            odometry_noise: crate::OdometryNoise::default(),
            comment: String::new(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse {
        path: std::path::PathBuf,
        message: String,
    },
}

impl MapperConfig {
    /// Read a JSON config; missing keys keep their defaults, unknown keys are an error.
    pub fn load(path: &Path) -> Result<MapperConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let cfg: MapperConfig = serde_json::from_str(&text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|message| ConfigError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<(), String> {
        let bad = |k: &str, want: &str| Err(format!("key {k}: expected {want}"));
        if !(self.resolution >= MIN_RESOLUTION_M && self.resolution < 10.0) {
            return bad("resolution", "a cell size in metres, 0.01 <= r < 10");
        }
        self.check_bounds()?;
        if !(self.hit_probability > 0.5 && self.hit_probability < 1.0) {
            return bad("hit_probability", "0.5 < p < 1");
        }
        if !(self.miss_probability > 0.0 && self.miss_probability < 0.5) {
            return bad("miss_probability", "0 < p < 0.5");
        }
        if !(self.min_probability > 0.0
            && self.min_probability < self.max_probability
            && self.max_probability < 1.0)
        {
            return bad("min_probability/max_probability", "0 < min < max < 1");
        }
        if !(self.render_miss_probability > 0.0 && self.render_miss_probability < 0.5) {
            return bad("render_miss_probability", "0 < p < 0.5");
        }
        if !(0.0..1.0).contains(&self.rescue_min_score) {
            return bad(
                "rescue_min_score",
                "0 <= s < 1 (0 disables the wide re-search)",
            );
        }
        if self.rescue_min_gain.is_nan() || self.rescue_min_gain < 1.0 {
            return bad("rescue_min_gain", "a score ratio of at least 1");
        }
        if self.num_range_data == 0 {
            return bad("num_range_data", "at least 1");
        }
        if self.max_range.is_nan() || self.max_range <= self.min_range {
            return bad("max_range", "greater than min_range");
        }
        self.global_refinement.validate()
    }

    /// Every length and search of the config within the limits of docs/reliability.md, so no
    /// allocation or loop is sized by an unchecked number.
    fn check_bounds(&self) -> Result<(), String> {
        let length = |k: &str, v: f64, max: f64| -> Result<(), String> {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(format!("key {k}: expected 0 to {max} m, found {v}"))
            }
        };
        length("min_range", self.min_range, MAX_RANGE_M)?;
        length("max_range", self.max_range, MAX_RANGE_M)?;
        length("max_free_ray", self.max_free_ray, MAX_RANGE_M)?;
        length("voxel_filter_size", self.voxel_filter_size, 10.0)?;
        let r = self.resolution;
        check_search("correlative", &self.correlative, r)?;
        check_search("rescue", &self.rescue, r)?;
        let s = &self.loop_closure.search;
        let bnb = CorrelativeParams {
            linear_search_window: s.linear_search_window,
            angular_search_window: s.angular_search_window,
            max_step_range: s.max_step_range,
            ..CorrelativeParams::default()
        };
        check_search("loop_closure.search", &bnb, r)?;
        if s.branch_and_bound_depth > 16 {
            return Err(format!(
                "key loop_closure.search.branch_and_bound_depth: expected at most 16, found {}",
                s.branch_and_bound_depth
            ));
        }
        length(
            "loop_closure.max_constraint_distance",
            self.loop_closure.max_constraint_distance,
            MAX_RANGE_M,
        )
    }

    fn logodds(&self) -> LogOddsParams {
        LogOddsParams {
            p_hit: self.hit_probability,
            p_miss: self.miss_probability,
            p_min: self.min_probability,
            p_max: self.max_probability,
        }
    }

    pub fn thresholds(&self) -> Thresholds {
        Thresholds {
            occupied: self.occupied_threshold,
            free: self.free_threshold,
        }
    }
}

/// The finest mapper cell size (metres).
pub const MIN_RESOLUTION_M: f64 = 0.01;
/// The longest range, free ray or search distance (metres) a config may give.
pub const MAX_RANGE_M: f64 = 1000.0;
/// The most poses one correlative or branch-and-bound search may score.
pub const MAX_SEARCH_CANDIDATES: f64 = 1e8;

/// A search window within bounds: ± 100 m, ± π, and at most [`MAX_SEARCH_CANDIDATES`] poses
/// at cell size `resolution` (the angular step is one cell of arc at `max_step_range`).
fn check_search(key: &str, p: &CorrelativeParams, resolution: f64) -> Result<(), String> {
    let (lin, ang, range) = (
        p.linear_search_window,
        p.angular_search_window,
        p.max_step_range,
    );
    if !(lin.is_finite() && (0.0..=100.0).contains(&lin)) {
        return Err(format!(
            "key {key}.linear_search_window: expected 0 to 100 m, found {lin}"
        ));
    }
    if !(ang.is_finite() && (0.0..=std::f64::consts::PI).contains(&ang)) {
        return Err(format!(
            "key {key}.angular_search_window: expected 0 to π rad, found {ang}"
        ));
    }
    if !(range.is_finite() && range > 0.0 && range <= MAX_RANGE_M) {
        return Err(format!(
            "key {key}.max_step_range: expected 0 < r <= {MAX_RANGE_M} m, found {range}"
        ));
    }
    let side = 2.0 * (lin / resolution).ceil() + 1.0;
    let angles = 2.0 * (ang * range / resolution).ceil() + 1.0;
    let n = side * side * angles;
    if n > MAX_SEARCH_CANDIDATES {
        return Err(format!(
            "key {key}: the window (± {lin} m, ± {ang} rad at {resolution} m/cell) is {n:.3e} candidate poses, over the limit of {MAX_SEARCH_CANDIDATES:e}"
        ));
    }
    Ok(())
}

/// Loop-closure batches at least this large are searched on rayon's pool.
const PARALLEL_MIN_PAIRS: usize = 16;

/// One accepted scan.
#[derive(Clone, Debug)]
pub struct Node {
    pub timestamp: f64,
    pub odom: Pose2,
    /// Pose in the local-SLAM frame.
    pub local: Pose2,
    /// Optimised pose in the map frame.
    pub global: Pose2,
    /// Score of the local correlative match (mean probability of the hits; 0 without one).
    pub match_score: f64,
    /// The low-score wide search ran and its result was taken.
    pub rescued: bool,
    pub points: ScanPoints,
    matching: Vec<(f64, f64)>,
    submaps: Vec<usize>,
}

struct SubmapEntry {
    submap: Submap,
    global: Pose2,
    grids: Option<PrecomputedGrids>,
    nodes: Vec<usize>,
}

/// Counters for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MapperStats {
    pub scans_seen: usize,
    pub nodes: usize,
    pub submaps: usize,
    pub loop_searches: usize,
    pub loop_constraints: usize,
    pub optimizations: usize,
    pub refinement: RefinementStats,
}

pub struct Mapper2d {
    cfg: MapperConfig,
    nodes: Vec<Node>,
    submaps: Vec<SubmapEntry>,
    active: Vec<usize>,
    /// (submap, node, submap_from_node, is_loop)
    constraints: Vec<(usize, usize, Pose2, bool)>,
    global_from_local: Pose2,
    rng: rand_chacha::ChaCha8Rng,
    stats: MapperStats,
    last_optimized_at: usize,
}

impl Mapper2d {
    pub fn new(cfg: MapperConfig) -> Mapper2d {
        let rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
        Mapper2d {
            cfg,
            nodes: Vec::new(),
            submaps: Vec::new(),
            active: Vec::new(),
            constraints: Vec::new(),
            global_from_local: Pose2::default(),
            rng,
            stats: MapperStats::default(),
            last_optimized_at: 0,
        }
    }

    pub fn config(&self) -> &MapperConfig {
        &self.cfg
    }

    pub fn stats(&self) -> MapperStats {
        self.stats
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Feed one scan with its odometry guess (`world_from_sensor` in any consistent frame).
    /// Returns the scan's optimised map pose, or `None` when the motion filter dropped it.
    pub fn insert(&mut self, scan: &LaserScan, odom: Pose2) -> Option<Pose2> {
        self.stats.scans_seen += 1;
        let cfg = self.cfg.clone();
        if let Some(last) = self.nodes.last() {
            let d = last.odom.inverse().compose(&odom);
            let mf = &cfg.motion_filter;
            if scan.timestamp - last.timestamp <= mf.max_time_seconds
                && d.x.hypot(d.y) <= mf.max_distance_meters
                && d.yaw.abs() <= mf.max_angle_radians
            {
                return None;
            }
        }
        let points = ScanPoints::from_scan(scan, cfg.min_range, cfg.max_range, cfg.max_free_ray);
        let matching = voxel_filter(&points.hits, cfg.voxel_filter_size);
        let predicted = match self.nodes.last() {
            Some(last) => last.local.compose(&last.odom.inverse().compose(&odom)),
            None => odom,
        };
        let mut local = predicted;
        let (mut match_score, mut rescued) = (0.0, false);
        if let Some(&sid) = self.active.first() {
            let view = self.submaps[sid].submap.view();
            let outside = cfg.min_probability as f32;
            let start = if cfg.use_correlative_matching {
                match correlative_match(view, &matching, &predicted, &cfg.correlative, outside) {
                    Some((p, s)) if s < cfg.rescue_min_score => {
                        // Take the wide result only when it scores clearly better.
                        match correlative_match(view, &matching, &predicted, &cfg.rescue, outside) {
                            Some((w, ws)) if ws > s * cfg.rescue_min_gain => {
                                match_score = ws;
                                rescued = true;
                                w
                            }
                            _ => {
                                // A weak match that is not clearly better than the odometry
                                // guess itself is ambiguous (corridors, clutter): keep the guess.
                                let at_guess = CorrelativeParams {
                                    linear_search_window: 0.0,
                                    angular_search_window: 0.0,
                                    ..cfg.correlative
                                };
                                let s0 = correlative_match(
                                    view, &matching, &predicted, &at_guess, outside,
                                )
                                .map_or(0.0, |r| r.1);
                                if s > s0 * cfg.rescue_min_gain {
                                    match_score = s;
                                    p
                                } else {
                                    match_score = s0;
                                    predicted
                                }
                            }
                        }
                    }
                    Some((p, s)) => {
                        match_score = s;
                        p
                    }
                    None => predicted,
                }
            } else {
                predicted
            };
            local = refine(view, &matching, &start, &start, &cfg.refine, outside);
        }
        // Submap bookkeeping: a new submap every num_range_data scans, two active at a time.
        let need_new = match self.active.last() {
            None => true,
            Some(&s) => self.submaps[s].submap.num_scans() >= cfg.num_range_data,
        };
        if need_new {
            let submap = Submap::new(
                local,
                cfg.resolution,
                cfg.logodds(),
                cfg.max_free_ray.max(2.0) + 1.0,
                cfg.min_probability as f32,
            );
            self.submaps.push(SubmapEntry {
                submap,
                global: self.global_from_local.compose(&local),
                grids: None,
                nodes: Vec::new(),
            });
            self.active.push(self.submaps.len() - 1);
            self.stats.submaps += 1;
        }
        let id = self.nodes.len();
        for &s in &self.active {
            let e = &mut self.submaps[s];
            e.submap.insert(local, points.clone());
            e.nodes.push(id);
            let rel = e.submap.local_pose.inverse().compose(&local);
            self.constraints.push((s, id, rel, false));
        }
        let global = self.global_from_local.compose(&local);
        self.nodes.push(Node {
            timestamp: scan.timestamp,
            odom,
            local,
            global,
            match_score,
            rescued,
            points,
            matching,
            submaps: self.active.clone(),
        });
        self.stats.nodes += 1;
        // Finish the oldest submap once it holds 2·num_range_data scans.
        let mut finished = None;
        if let Some(&s) = self.active.first()
            && self.submaps[s].submap.num_scans() >= 2 * cfg.num_range_data
        {
            self.finish_submap(s);
            self.active.remove(0);
            finished = Some(s);
        }
        if cfg.loop_closure.enabled {
            let candidates: Vec<usize> = self
                .submaps
                .iter()
                .enumerate()
                .filter(|(s, e)| e.grids.is_some() && !self.nodes[id].submaps.contains(s))
                .map(|(s, _)| s)
                .collect();
            // Pick the pairs first (distance gate and the seeded sampling, in a fixed order),
            // then search them in parallel: the constraints are the same as sequentially.
            let ratio = cfg.loop_closure.sampling_ratio;
            let mut pairs = Vec::new();
            for s in candidates {
                if let Some(guess) = self.loop_candidate(id, s, ratio) {
                    pairs.push((id, s, guess));
                }
            }
            if let Some(s) = finished {
                for n in 0..id {
                    if !self.nodes[n].submaps.contains(&s)
                        && let Some(guess) = self.loop_candidate(n, s, ratio)
                    {
                        pairs.push((n, s, guess));
                    }
                }
            }
            // Small batches (a new node against a few submaps) stay on this thread: waking
            // the pool costs more than it saves and its idle spinning burns CPU.
            let found: Vec<Option<(usize, usize, Pose2)>> = if pairs.len() >= PARALLEL_MIN_PAIRS {
                use rayon::prelude::*;
                pairs
                    .par_iter()
                    .map(|&(n, s, guess)| self.search_loop(n, s, &guess))
                    .collect()
            } else {
                pairs
                    .iter()
                    .map(|&(n, s, guess)| self.search_loop(n, s, &guess))
                    .collect()
            };
            for (n, s, rel) in found.into_iter().flatten() {
                self.constraints.push((s, n, rel, true));
                self.stats.loop_constraints += 1;
            }
        }
        if cfg.optimize_every_n_nodes > 0
            && self.nodes.len() - self.last_optimized_at >= cfg.optimize_every_n_nodes
        {
            self.optimize(cfg.optimization_iterations);
        }
        self.nodes.last().map(|n| n.global)
    }

    fn finish_submap(&mut self, s: usize) {
        let depth = self.cfg.loop_closure.search.branch_and_bound_depth;
        let e = &mut self.submaps[s];
        e.grids = Some(PrecomputedGrids::new(e.submap.view(), depth));
        e.submap.finish();
    }

    /// Whether node `n` is searched in finished submap `s` (distance gate, then the seeded
    /// sampling); returns the search's guess, the node in the submap's local frame.
    fn loop_candidate(&mut self, n: usize, s: usize, ratio: f64) -> Option<Pose2> {
        let lc = self.cfg.loop_closure;
        let entry = &self.submaps[s];
        let node = &self.nodes[n];
        let dist = (entry.global.x - node.global.x).hypot(entry.global.y - node.global.y);
        if dist > lc.max_constraint_distance {
            return None;
        }
        if ratio < 1.0 && self.rng.random::<f64>() >= ratio {
            return None;
        }
        entry.grids.as_ref()?;
        self.stats.loop_searches += 1;
        // The node in the submap's local frame, from the current global estimates.
        Some(
            entry
                .submap
                .local_pose
                .compose(&entry.global.inverse().compose(&node.global)),
        )
    }

    /// Branch and bound plus refinement of node `n` in finished submap `s`; returns
    /// `(n, s, submap_from_node)` when the match is accepted.
    fn search_loop(&self, n: usize, s: usize, guess: &Pose2) -> Option<(usize, usize, Pose2)> {
        let lc = &self.cfg.loop_closure;
        let entry = &self.submaps[s];
        let node = &self.nodes[n];
        let grids = entry.grids.as_ref()?;
        let (found, _) = match_bnb(grids, &node.matching, guess, &lc.search, lc.min_score)?;
        let view = entry.submap.cached_view()?;
        let refined = refine(
            view,
            &node.matching,
            &found,
            &found,
            &lc.refine,
            self.cfg.min_probability as f32,
        );
        Some((n, s, entry.submap.local_pose.inverse().compose(&refined)))
    }

    /// Optimise the pose graph and update every node and submap pose.
    pub fn optimize(&mut self, iterations: usize) {
        self.last_optimized_at = self.nodes.len();
        if self.nodes.is_empty() {
            return;
        }
        self.stats.optimizations += 1;
        let cfg = &self.cfg;
        let nn = self.nodes.len();
        let mut g = PoseGraph::default();
        for n in &self.nodes {
            g.add_node(n.global, false);
        }
        for (k, e) in self.submaps.iter().enumerate() {
            g.add_node(e.global, k == 0);
        }
        let intra = diagonal_information(cfg.intra_translation_weight, cfg.intra_rotation_weight);
        let lc = &cfg.loop_closure;
        let lo = diagonal_information(lc.translation_weight, lc.rotation_weight);
        for &(s, n, rel, is_loop) in &self.constraints {
            g.add_edge(Edge {
                i: nn + s,
                j: n,
                measurement: rel,
                information: if is_loop { lo } else { intra },
                huber: is_loop.then_some(lc.huber_scale),
            });
        }
        let local = diagonal_information(cfg.local_translation_weight, cfg.local_rotation_weight);
        for k in 1..nn {
            g.add_edge(Edge {
                i: k - 1,
                j: k,
                measurement: self.nodes[k - 1]
                    .local
                    .inverse()
                    .compose(&self.nodes[k].local),
                information: local,
                huber: None,
            });
        }
        g.optimize(iterations);
        for (n, p) in self.nodes.iter_mut().zip(&g.poses) {
            n.global = *p;
        }
        for (e, p) in self.submaps.iter_mut().zip(&g.poses[nn..]) {
            e.global = *p;
        }
        // New scans continue from the newest node's corrected pose.
        if let Some(last) = self.nodes.last() {
            self.global_from_local = last.global.compose(&last.local.inverse());
        }
    }

    /// Final optimisation, then the global scan-to-map refinement when configured; the mapper
    /// can still render afterwards.
    pub fn finish(&mut self) -> MapperStats {
        self.optimize(self.cfg.final_optimization_iterations);
        self.refine_globally();
        self.stats
    }

    /// Re-match every scan against the map of all others (see [`crate::bundle`]) and move the
    /// submaps with the first scan of each, so that later insertions stay consistent.
    pub fn refine_globally(&mut self) {
        let params = self.cfg.global_refinement;
        if params.rounds == 0 || self.nodes.len() < 2 {
            return;
        }
        let before: Vec<Pose2> = self.nodes.iter().map(|n| n.global).collect();
        let mut poses = before.clone();
        let points: Vec<&[(f64, f64)]> = self.nodes.iter().map(|n| n.matching.as_slice()).collect();
        let odom: Vec<Pose2> = self.nodes.iter().map(|n| n.odom).collect();
        self.stats.refinement = refine_poses(&points, &mut poses, Some(&odom), &params);
        for (n, p) in self.nodes.iter_mut().zip(&poses) {
            n.global = *p;
        }
        for e in &mut self.submaps {
            if let Some(&first) = e.nodes.first() {
                // The submap keeps its pose relative to its first scan.
                let map_from_new = poses[first].compose(&before[first].inverse());
                e.global = map_from_new.compose(&e.global);
            }
        }
        if let Some(last) = self.nodes.last() {
            self.global_from_local = last.global.compose(&last.local.inverse());
        }
    }

    /// Node poses in the map frame.
    pub fn trajectory(&self) -> Trajectory {
        Trajectory::new(self.nodes.iter().map(|n| (n.timestamp, n.global)).collect())
    }

    /// Render all scans at their current map poses into one log-odds grid (RTAB-Map's
    /// "full update": the map follows every loop closure).
    pub fn render(&self) -> LogOddsGrid {
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for n in &self.nodes {
            let (a, b) = n.points.bounds(&n.global);
            lo = (lo.0.min(a.0), lo.1.min(a.1));
            hi = (hi.0.max(b.0), hi.1.max(b.1));
        }
        if !lo.0.is_finite() {
            lo = (0.0, 0.0);
            hi = (0.0, 0.0);
        }
        let meta = meta_covering(lo, hi, 1.0, self.cfg.resolution);
        let params = LogOddsParams {
            p_miss: self.cfg.render_miss_probability,
            ..self.cfg.logodds()
        };
        let mut grid = LogOddsGrid::new(meta, params);
        for n in &self.nodes {
            insert_points(&mut grid, &n.global, &n.points);
        }
        grid
    }

    /// Relative heading change between consecutive nodes, for diagnostics.
    pub fn max_step_rotation(&self) -> f64 {
        self.nodes
            .windows(2)
            .map(|w| wrap_angle(w[1].global.yaw - w[0].global.yaw).abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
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
            let i = (((a + std::f64::consts::PI) / std::f64::consts::TAU * 360.0).round() as usize)
                % 360;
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
}
