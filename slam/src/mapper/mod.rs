//! The 2-D mapper (Cartographer's design, compact): motion filter → scan-to-submap matching
//! (correlative search + grid refinement, odometry increments as the guess) → two active
//! submaps → loop closure by branch and bound against finished submaps → sparse pose graph
//! (submap and node poses; intra-submap, consecutive-node and Huber-robust loop edges) → the
//! map re-rendered from optimised poses.
//!
//! Files: [`config`] (every knob), [`motion_filter`], [`matching`] (scan-to-submap),
//! `submaps` (active submaps and their bookkeeping), `loop_search` (candidates and branch and
//! bound); this file holds the nodes, the pose graph and rendering.
mod config;
mod loop_search;
pub mod matching;
mod motion_filter;
mod submaps;

use ogm::{LogOddsGrid, LogOddsParams, Pose2, wrap_angle};
use rand::SeedableRng;
use serde::Serialize;

use crate::bnb::PrecomputedGrids;
use crate::bundle::{RefinementStats, refine_poses};
use crate::posegraph::{Edge, PoseGraph, diagonal_information};
use crate::submap::{ScanPoints, Submap, insert_points, meta_covering, voxel_filter};
use crate::{LaserScan, Trajectory};

pub use config::{LoopClosure, MapperConfig, MapperConfigError, OdometryUncertainty};
pub use motion_filter::MotionFilter;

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
    /// Odometry distance travelled from the first node to this one (metres).
    pub travelled: f64,
    /// Information of the local pose (match and odometry fused; zero without fusion).
    pub information: crate::posegraph::Mat3,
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
    /// Loop closures accepted (kept in the pose graph at the end).
    pub loop_constraints: usize,
    /// Loop-closure matches found but rejected by the acceptance checks.
    pub loop_rejected: usize,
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
    /// Loop closures added so far, and that count at the last optimisation.
    loops_added: usize,
    loops_at_last_optimization: usize,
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
            loops_added: 0,
            loops_at_last_optimization: 0,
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
        if let Some(last) = self.nodes.last()
            && !cfg
                .motion_filter
                .passes(last.timestamp, &last.odom, scan.timestamp, &odom)
        {
            return None;
        }
        let points = ScanPoints::from_scan(scan, cfg.min_range, cfg.max_range, cfg.max_free_ray);
        let matching = voxel_filter(&points.hits, cfg.voxel_filter_size);
        let step = match self.nodes.last() {
            Some(last) => last.odom.inverse().compose(&odom),
            None => Pose2::default(),
        };
        let predicted = match self.nodes.last() {
            Some(last) => last.local.compose(&step),
            None => odom,
        };
        let m = match self.active.first() {
            Some(&sid) => matching::match_scan(
                &cfg,
                self.submaps[sid].submap.view(),
                &matching,
                &predicted,
                &step,
            ),
            None => matching::LocalMatch {
                pose: predicted,
                score: 0.0,
                rescued: false,
                information: [[0.0; 3]; 3],
            },
        };
        let local = m.pose;
        let id = self.add_to_submaps(&local, &points);
        let global = self.global_from_local.compose(&local);
        self.nodes.push(Node {
            timestamp: scan.timestamp,
            odom,
            local,
            global,
            match_score: m.score,
            rescued: m.rescued,
            information: m.information,
            travelled: self.nodes.last().map_or(0.0, |l| l.travelled) + step.x.hypot(step.y),
            points,
            matching,
            submaps: self.active.clone(),
        });
        self.stats.nodes += 1;
        let finished = self.finish_full_submap();
        if cfg.loop_closure.enabled {
            self.search_loops(id, finished);
        }
        if cfg.optimize_every_n_nodes > 0
            && self.nodes.len() - self.last_optimized_at >= cfg.optimize_every_n_nodes
        {
            // Without a new loop closure the graph holds only local SLAM's own, consistent
            // edges: solving it again would not move anything.
            if cfg.optimize_only_after_new_loops
                && self.loops_added == self.loops_at_last_optimization
            {
                self.last_optimized_at = self.nodes.len();
            } else {
                self.optimize(cfg.optimization_iterations);
            }
        }
        self.nodes.last().map(|n| n.global)
    }

    /// Optimise the pose graph and update every node and submap pose. Loop closures that the
    /// optimised graph still violates by more than the configured residual are dropped, and
    /// the graph is solved again without them.
    pub fn optimize(&mut self, iterations: usize) {
        self.last_optimized_at = self.nodes.len();
        self.loops_at_last_optimization = self.loops_added;
        if self.nodes.is_empty() {
            return;
        }
        self.stats.optimizations += 1;
        let nn = self.nodes.len();
        let mut g = self.build_graph();
        g.optimize(iterations);
        for _ in 0..3 {
            let bad = self.violated_loops(&g.poses);
            if bad.is_empty() {
                break;
            }
            self.stats.loop_rejected += bad.len();
            self.stats.loop_constraints -= bad.len();
            let mut k = 0;
            self.constraints.retain(|_| {
                k += 1;
                !bad.contains(&(k - 1))
            });
            let poses = g.poses;
            g = self.build_graph();
            g.poses = poses;
            g.optimize(iterations);
        }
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

    /// The pose graph of every node and submap at the current estimates: intra-submap and
    /// consecutive-node edges from local SLAM, Huber-robust loop edges.
    fn build_graph(&self) -> PoseGraph {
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
                information: if is_loop { lo } else { self.shaped(&intra, n) },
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
                information: self.shaped(&local, k),
                huber: None,
            });
        }
        g
    }

    /// `base` (a diagonal local-SLAM edge information) with its translation block shaped like
    /// node `n`'s match information: full weight along the direction the match pins best, less
    /// along the one it cannot see (a corridor's axis), so loop closures can stretch it.
    fn shaped(&self, base: &crate::posegraph::Mat3, n: usize) -> crate::posegraph::Mat3 {
        let node = &self.nodes[n];
        let min_ratio = self.cfg.min_local_information_ratio;
        if min_ratio >= 1.0 {
            return *base;
        }
        // The edge error is in the node's frame: turn the world-axes information into it.
        let i = &node.information;
        let (s, c) = node.local.yaw.sin_cos();
        let (a, b, d) = (i[0][0], 0.5 * (i[0][1] + i[1][0]), i[1][1]);
        let bxx = c * c * a + 2.0 * c * s * b + s * s * d;
        let byy = s * s * a - 2.0 * c * s * b + c * c * d;
        let bxy = -c * s * a + (c * c - s * s) * b + c * s * d;
        let mean = 0.5 * (bxx + byy);
        let root = (0.25 * (bxx - byy).powi(2) + bxy * bxy).sqrt();
        let (l1, l2) = (mean + root, mean - root);
        if l1.is_nan() || l1 <= 0.0 {
            return *base;
        }
        let ratio = (l2 / l1).clamp(min_ratio, 1.0);
        // Unit eigenvector of the smaller eigenvalue.
        let (vx, vy) = if bxy.abs() > 1e-12 * l1 {
            let (x, y) = (l2 - byy, bxy);
            let n = x.hypot(y);
            (x / n, y / n)
        } else if bxx < byy {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        let w = base[0][0];
        let k = 1.0 - ratio;
        let mut out = *base;
        out[0][0] = w * (1.0 - k * vx * vx);
        out[1][1] = w * (1.0 - k * vy * vy);
        out[0][1] = -w * k * vx * vy;
        out[1][0] = out[0][1];
        out
    }

    /// Indices in `constraints` of the loop closures that `poses` (nodes, then submaps)
    /// violate by more than the configured residual.
    fn violated_loops(&self, poses: &[Pose2]) -> Vec<usize> {
        let lc = &self.cfg.loop_closure;
        if lc.max_residual_translation <= 0.0 {
            return Vec::new();
        }
        let nn = self.nodes.len();
        self.constraints
            .iter()
            .enumerate()
            .filter(|(_, c)| c.3)
            .filter(|(_, (s, n, rel, _))| {
                let (s, n, rel) = (*s, *n, *rel);
                let got = poses[nn + s].inverse().compose(&poses[n]);
                let e = rel.inverse().compose(&got);
                e.x.hypot(e.y) > lc.max_residual_translation
                    || wrap_angle(e.yaw).abs() > lc.max_residual_rotation
            })
            .map(|(k, _)| k)
            .collect()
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

    /// The accepted loop closures: `(first node of the submap, node, submap_from_node)`; the
    /// submap's frame is its first node's local pose.
    pub fn loop_closures(&self) -> Vec<(usize, usize, Pose2)> {
        self.constraints
            .iter()
            .filter(|c| c.3)
            .filter_map(|&(s, n, rel, _)| {
                let first = *self.submaps[s].nodes.first()?;
                // submap_from_node with the submap frame at its first node's local pose.
                let from_first = self.submaps[s]
                    .submap
                    .local_pose
                    .inverse()
                    .compose(&self.nodes[first].local);
                Some((first, n, from_first.inverse().compose(&rel)))
            })
            .collect()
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
mod tests;
