//! Global scan-to-map refinement after the pose graph (a "scan-to-map bundle"): every scan is
//! matched again, at its optimised pose, against a smoothed hit map of all *other* scans, and
//! the matches become absolute pose measurements in a small graph that also keeps consecutive
//! scans close to their current relative pose. A few rounds, coarse to fine.
//!
//! Why: submaps built by local SLAM carry its errors (on the sparse Intel log consecutive scans
//! are up to 1 m and 30° apart, and some increments are off by decimetres). Loop constraints
//! against such submaps cannot remove errors inside them, and the stiff consecutive edges of
//! the main graph keep them. Matching each scan against the whole map removes both.
//!
//! The map is a likelihood field: hits are counted per cell, blurred by a Gaussian of
//! `sigma`, and mapped to `L / (L + saturation)` in [0, 1). Because the field is linear in the
//! hits, a scan's own contribution is removed exactly (up to the cell quantisation) before it
//! is matched, so a scan is never pulled towards where it already is.
// 3×3 matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
use ogm::{GridMeta, Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::matcher::{CorrelativeParams, RefineParams, correlative_match, refine, score};
use crate::posegraph::{Edge, Mat3, PoseGraph, diagonal_information};
use crate::submap::{ProbabilityView, meta_covering};

/// Settings of the global refinement (`global_refinement` in the mapper config).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GlobalRefinement {
    /// Rounds of re-matching; 0 disables the stage.
    pub rounds: usize,
    /// Gaussian blur of the first round (metres); later rounds shrink it geometrically.
    pub sigma_start: f64,
    /// Blur of the last round (metres).
    pub sigma_end: f64,
    /// Finest cell size of the field; a round uses max(this, sigma / 2).
    pub resolution: f64,
    /// The field reaches 0.5 at this multiple of the median blurred mass at the hit cells.
    /// Relative, because the mass grows with the number of scans that saw a wall: with an
    /// absolute one, walls seen often saturate into flat plateaus without a gradient.
    pub saturation: f64,
    /// Scan-to-field Gauss–Newton; its prior ties the pose to the current estimate.
    pub refine: RefineParams,
    /// Matches scoring below this (mean field value of the points) add no measurement.
    pub min_score: f64,
    /// Weights of the absolute measurement from each match.
    pub match_translation_weight: f64,
    pub match_rotation_weight: f64,
    /// When > 0, the information of each match is this times Σ jᵀj over its points (j: the
    /// gradient of the field value by (x, y, θ)) instead of the fixed weights above, so a
    /// scan in a corridor constrains only across it.
    pub match_information_scale: f64,
    /// Weights of the odometry increment between consecutive scans (0 = not used); Huber
    /// with `odometry_huber` on the whitened error.
    pub odometry_translation_weight: f64,
    pub odometry_rotation_weight: f64,
    pub odometry_huber: f64,
    /// Weights keeping consecutive scans at their current relative pose (spreads the
    /// corrections along the trajectory, and holds scans without a good match).
    pub smooth_translation_weight: f64,
    pub smooth_rotation_weight: f64,
    /// In the first round, a scan whose match scores below this fraction of the round's
    /// median score is searched again with `rescue` (a wide correlative window): local SLAM
    /// leaves a few scans tens of degrees off, beyond the reach of Gauss–Newton. 0 disables.
    pub rescue_below: f64,
    pub rescue: CorrelativeParams,
    /// The re-searched pose replaces the refined one only when it scores this much more.
    pub rescue_min_gain: f64,
    /// Points farther than this from the sensor are not matched (metres): far returns are
    /// the most affected by heading error and by the beam's footprint.
    pub max_range: f64,
}

impl Default for GlobalRefinement {
    fn default() -> Self {
        GlobalRefinement {
            rounds: 0,
            sigma_start: 0.15,
            sigma_end: 0.035,
            resolution: 0.025,
            saturation: 2.0,
            refine: RefineParams {
                occupied_space_weight: 1.0,
                translation_weight: 1.0,
                rotation_weight: 1.0,
                max_iterations: 20,
            },
            min_score: 0.1,
            match_translation_weight: 100.0,
            match_rotation_weight: 300.0,
            match_information_scale: 0.0,
            odometry_translation_weight: 10.0,
            odometry_rotation_weight: 30.0,
            odometry_huber: 3.0,
            smooth_translation_weight: 5.0,
            smooth_rotation_weight: 15.0,
            rescue_below: 0.6,
            rescue: CorrelativeParams {
                linear_search_window: 0.5,
                angular_search_window: 35f64.to_radians(),
                translation_delta_cost_weight: 0.0,
                rotation_delta_cost_weight: 0.0,
                max_step_range: 15.0,
            },
            rescue_min_gain: 1.2,
            max_range: 30.0,
        }
    }
}

impl GlobalRefinement {
    pub fn validate(&self) -> Result<(), String> {
        let bad = |k: &str, want: &str| Err(format!("key global_refinement.{k}: expected {want}"));
        if self.rounds == 0 {
            return Ok(());
        }
        if !(self.resolution > 0.0 && self.resolution < 10.0) {
            return bad("resolution", "a cell size in metres, 0 < r < 10");
        }
        if !(self.sigma_end >= self.resolution && self.sigma_start >= self.sigma_end) {
            return bad(
                "sigma_start/sigma_end",
                "resolution <= sigma_end <= sigma_start",
            );
        }
        if self.saturation.is_nan() || self.saturation <= 0.0 {
            return bad("saturation", "a positive hit mass");
        }
        if !(self.match_translation_weight > 0.0 && self.match_rotation_weight > 0.0) {
            return bad("match_*_weight", "positive weights");
        }
        if !(self.smooth_translation_weight >= 0.0 && self.smooth_rotation_weight >= 0.0) {
            return bad("smooth_*_weight", "weights >= 0");
        }
        Ok(())
    }

    /// Blur of round `k` of `rounds`: geometric from `sigma_start` to `sigma_end`.
    fn sigma(&self, k: usize) -> f64 {
        if self.rounds <= 1 {
            return self.sigma_end;
        }
        let t = k as f64 / (self.rounds - 1) as f64;
        self.sigma_start * (self.sigma_end / self.sigma_start).powf(t)
    }
}

/// What the refinement did, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RefinementStats {
    pub rounds: usize,
    /// Matches of the last round that passed `min_score`.
    pub matched: usize,
    /// Scans whose wide re-search was taken (first round).
    pub rescued: usize,
    /// Mean pose change of the last round (metres).
    pub last_mean_shift: f64,
}

/// Σ jᵀj over the points at `pose`, j = ∂(field value)/∂(x, y, θ) in world units.
fn gradient_information(view: &ProbabilityView, points: &[(f64, f64)], pose: &Pose2) -> Mat3 {
    let m = &view.meta;
    let inv = 1.0 / m.resolution;
    let (s, c) = pose.yaw.sin_cos();
    let mut h = [[0.0; 3]; 3];
    for &(px, py) in points {
        let (wx, wy) = pose.transform(px, py);
        let (_, gx, gy) = view.interpolate((wx - m.origin.x) * inv, (wy - m.origin.y) * inv, 0.0);
        let (dx, dy) = (gx * inv, gy * inv);
        let j = [dx, dy, dx * (-s * px - c * py) + dy * (c * px - s * py)];
        for a in 0..3 {
            for b in 0..3 {
                h[a][b] += j[a] * j[b];
            }
        }
    }
    h
}

/// The blurred hit field and the view matching reads.
struct Field {
    view: ProbabilityView,
    mass: Vec<f32>,
    /// Separable kernel, `radius` cells each side.
    kernel: Vec<f32>,
    radius: i64,
    saturation: f32,
}

impl Field {
    fn cell(&self, x: f64, y: f64) -> (i64, i64) {
        let m = &self.view.meta;
        (
            ((x - m.origin.x) / m.resolution).floor() as i64,
            ((y - m.origin.y) / m.resolution).floor() as i64,
        )
    }

    fn build(meta: GridMeta, sigma: f64, saturation: f64, cells: &[(i64, i64)]) -> Field {
        let (w, h) = (meta.width, meta.height);
        let radius = (3.0 * sigma / meta.resolution).ceil() as i64;
        let kernel: Vec<f32> = (-radius..=radius)
            .map(|d| {
                let x = d as f64 * meta.resolution / sigma;
                (-0.5 * x * x).exp() as f32
            })
            .collect();
        let mut counts = vec![0f32; w * h];
        for &(ix, iy) in cells {
            if ix >= 0 && iy >= 0 && (ix as usize) < w && (iy as usize) < h {
                counts[iy as usize * w + ix as usize] += 1.0;
            }
        }
        // Separable blur: rows, then columns.
        let mut rows = vec![0f32; w * h];
        for y in 0..h {
            let row = &counts[y * w..(y + 1) * w];
            for (x, &c) in row.iter().enumerate() {
                if c == 0.0 {
                    continue;
                }
                let lo = (x as i64 - radius).max(0) as usize;
                let hi = (x as i64 + radius).min(w as i64 - 1) as usize;
                for xx in lo..=hi {
                    rows[y * w + xx] += c * kernel[(xx as i64 - x as i64 + radius) as usize];
                }
            }
        }
        let mut mass = vec![0f32; w * h];
        for y in 0..h {
            let lo = (y as i64 - radius).max(0) as usize;
            let hi = (y as i64 + radius).min(h as i64 - 1) as usize;
            for yy in lo..=hi {
                let k = kernel[(yy as i64 - y as i64 + radius) as usize];
                let (src, dst) = (y * w, yy * w);
                for x in 0..w {
                    mass[dst + x] += k * rows[src + x];
                }
            }
        }
        let mut at_hits: Vec<f32> = cells
            .iter()
            .filter(|&&(ix, iy)| ix >= 0 && iy >= 0 && (ix as usize) < w && (iy as usize) < h)
            .map(|&(ix, iy)| mass[iy as usize * w + ix as usize])
            .collect();
        let median = if at_hits.is_empty() {
            1.0
        } else {
            let mid = at_hits.len() / 2;
            *at_hits.select_nth_unstable_by(mid, f32::total_cmp).1
        };
        let sat = (saturation as f32 * median).max(1e-6);
        let prob = mass.iter().map(|&l| l / (l + sat)).collect();
        Field {
            view: ProbabilityView { meta, prob },
            mass,
            kernel,
            radius,
            saturation: sat,
        }
    }

    /// Add `sign` times the kernel of each cell (a scan's own hits) and update the view there.
    fn stamp(&mut self, cells: &[(i64, i64)], sign: f32) {
        let (w, h) = (self.view.meta.width as i64, self.view.meta.height as i64);
        let r = self.radius;
        for &(cx, cy) in cells {
            if cx < 0 || cy < 0 || cx >= w || cy >= h {
                continue;
            }
            for dy in -r..=r {
                let y = cy + dy;
                if y < 0 || y >= h {
                    continue;
                }
                let ky = self.kernel[(dy + r) as usize];
                for dx in -r..=r {
                    let x = cx + dx;
                    if x < 0 || x >= w {
                        continue;
                    }
                    let i = (y * w + x) as usize;
                    // Rounding can leave −1e-7 after removal; the field is a mass, never < 0.
                    let l = (self.mass[i] + sign * ky * self.kernel[(dx + r) as usize]).max(0.0);
                    self.mass[i] = l;
                    self.view.prob[i] = l / (l + self.saturation);
                }
            }
        }
    }
}

/// Refine `poses` (map frame, one per scan) against the map of the other scans; `points[k]` are
/// scan k's hits in its sensor frame. Returns what it did; poses are updated in place.
pub fn refine_poses(
    points: &[&[(f64, f64)]],
    poses: &mut [Pose2],
    odometry: Option<&[Pose2]>,
    params: &GlobalRefinement,
) -> RefinementStats {
    let mut stats = RefinementStats::default();
    let n = poses.len().min(points.len());
    if params.rounds == 0 || n < 2 {
        return stats;
    }
    let max_r2 = params.max_range * params.max_range;
    let scans: Vec<Vec<(f64, f64)>> = points[..n]
        .iter()
        .map(|p| {
            p.iter()
                .copied()
                .filter(|&(x, y)| x * x + y * y <= max_r2)
                .collect()
        })
        .collect();
    for round in 0..params.rounds {
        let sigma = params.sigma(round);
        let res = params.resolution.max(sigma / 2.0);
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (pose, pts) in poses.iter().zip(&scans) {
            for &(x, y) in pts {
                let (wx, wy) = pose.transform(x, y);
                lo = (lo.0.min(wx), lo.1.min(wy));
                hi = (hi.0.max(wx), hi.1.max(wy));
            }
        }
        if !lo.0.is_finite() {
            return stats;
        }
        let meta = meta_covering(lo, hi, 4.0 * sigma + 1.0, res);
        let probe = Field {
            view: ProbabilityView {
                meta,
                prob: Vec::new(),
            },
            mass: Vec::new(),
            kernel: Vec::new(),
            radius: 0,
            saturation: 1.0,
        };
        let cells: Vec<Vec<(i64, i64)>> = poses
            .iter()
            .zip(&scans)
            .map(|(pose, pts)| {
                pts.iter()
                    .map(|&(x, y)| {
                        let (wx, wy) = pose.transform(x, y);
                        probe.cell(wx, wy)
                    })
                    .collect()
            })
            .collect();
        let all: Vec<(i64, i64)> = cells.iter().flatten().copied().collect();
        let mut field = Field::build(meta, sigma, params.saturation, &all);
        let rp = params.refine;
        let unary = diagonal_information(
            params.match_translation_weight,
            params.match_rotation_weight,
        );
        let mut found: Vec<(Pose2, f64)> = Vec::with_capacity(n);
        for k in 0..n {
            field.stamp(&cells[k], -1.0);
            let z = refine(&field.view, &scans[k], &poses[k], &poses[k], &rp, 0.0);
            found.push((z, score(&field.view, &scans[k], &z, 0.0)));
            field.stamp(&cells[k], 1.0);
        }
        if round == 0 && params.rescue_below > 0.0 {
            let mut sorted: Vec<f64> = found.iter().map(|f| f.1).collect();
            sorted.sort_by(f64::total_cmp);
            let weak = params.rescue_below * sorted[sorted.len() / 2];
            for k in 0..n {
                if found[k].1 >= weak {
                    continue;
                }
                field.stamp(&cells[k], -1.0);
                if let Some((c, _)) =
                    correlative_match(&field.view, &scans[k], &poses[k], &params.rescue, 0.0)
                {
                    let z = refine(&field.view, &scans[k], &c, &c, &rp, 0.0);
                    let s = score(&field.view, &scans[k], &z, 0.0);
                    if s > params.rescue_min_gain * found[k].1 {
                        found[k] = (z, s);
                        stats.rescued += 1;
                    }
                }
                field.stamp(&cells[k], 1.0);
            }
        }
        let found: Vec<Option<(Pose2, Mat3)>> = found
            .into_iter()
            .enumerate()
            .map(|(k, (z, s))| {
                if s < params.min_score {
                    return None;
                }
                if params.match_information_scale <= 0.0 {
                    return Some((z, unary));
                }
                field.stamp(&cells[k], -1.0);
                let mut h = gradient_information(&field.view, &scans[k], &z);
                field.stamp(&cells[k], 1.0);
                for (r, row) in h.iter_mut().enumerate() {
                    for v in row.iter_mut() {
                        *v *= params.match_information_scale;
                    }
                    // A floor so that no direction is entirely free.
                    row[r] += 1.0;
                }
                Some((z, h))
            })
            .collect();
        let mut g = PoseGraph::default();
        for p in poses.iter() {
            g.add_node(*p, false);
        }
        let anchor = g.add_node(Pose2::default(), true);
        let smooth = diagonal_information(
            params.smooth_translation_weight,
            params.smooth_rotation_weight,
        );
        let mut matched = 0;
        for (k, z) in found.iter().enumerate() {
            match z {
                Some((z, info)) => {
                    matched += 1;
                    g.add_edge(Edge {
                        i: anchor,
                        j: k,
                        measurement: *z,
                        information: *info,
                        huber: None,
                    });
                }
                // Without a match the scan is held where it is (weakly), so the graph never
                // has a free node.
                None => g.add_edge(Edge {
                    i: anchor,
                    j: k,
                    measurement: poses[k],
                    information: diagonal_information(1.0, 1.0),
                    huber: None,
                }),
            }
        }
        // Edges k-1 → k measuring the increments of `chain` (its first n poses).
        let add_chain = |g: &mut PoseGraph, chain: &[Pose2], information: Mat3, huber| {
            for k in 1..n {
                g.add_edge(Edge {
                    i: k - 1,
                    j: k,
                    measurement: chain[k - 1].inverse().compose(&chain[k]),
                    information,
                    huber,
                });
            }
        };
        if params.smooth_translation_weight > 0.0 || params.smooth_rotation_weight > 0.0 {
            add_chain(&mut g, poses, smooth, None);
        }
        if let Some(odom) = odometry.filter(|o| o.len() >= n)
            && (params.odometry_translation_weight > 0.0 || params.odometry_rotation_weight > 0.0)
        {
            let info = diagonal_information(
                params.odometry_translation_weight,
                params.odometry_rotation_weight,
            );
            add_chain(&mut g, odom, info, Some(params.odometry_huber));
        }
        g.optimize(10);
        let mut shift = 0.0;
        for (p, q) in poses.iter_mut().zip(&g.poses) {
            shift += (p.x - q.x).hypot(p.y - q.y);
            *p = Pose2::new(q.x, q.y, wrap_angle(q.yaw));
        }
        stats.rounds = round + 1;
        stats.matched = matched;
        stats.last_mean_shift = shift / n as f64;
    }
    stats
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matcher::tests::{cast, room};

    /// Scans along a path through the room at known poses, each pose jittered by a seeded
    /// few centimetres and a degree: the refinement must bring them back towards the truth.
    #[test]
    fn refinement_removes_injected_per_scan_jitter() {
        use rand::{Rng, SeedableRng};
        let walls = room();
        let truth: Vec<Pose2> = (0..30)
            .map(|k| {
                let t = k as f64 / 29.0;
                Pose2::new(-4.0 + 8.5 * t, -3.0 + 1.5 * (6.0 * t).sin().abs(), 0.3 * t)
            })
            .collect();
        let scans: Vec<Vec<(f64, f64)>> = truth.iter().map(|p| cast(&walls, p, 360).hits).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut poses: Vec<Pose2> = truth
            .iter()
            .map(|p| {
                let j = Pose2::new(
                    rng.random_range(-0.06..0.06),
                    rng.random_range(-0.06..0.06),
                    rng.random_range(-1.5f64..1.5).to_radians(),
                );
                p.compose(&j)
            })
            .collect();
        // Mean error of the relative poses 1 and 10 scans apart (the refinement has no
        // absolute frame, so absolute errors would measure the gauge).
        let err = |poses: &[Pose2]| -> (f64, f64) {
            let (mut t, mut r, mut m) = (0.0, 0.0, 0.0);
            for gap in [1, 10] {
                for k in gap..poses.len() {
                    let e = poses[k - gap]
                        .inverse()
                        .compose(&poses[k])
                        .compose(&truth[k - gap].inverse().compose(&truth[k]).inverse());
                    t += e.x.hypot(e.y);
                    r += e.yaw.abs().to_degrees();
                    m += 1.0;
                }
            }
            (t / m, r / m)
        };
        let before = err(&poses);
        let refs: Vec<&[(f64, f64)]> = scans.iter().map(|s| s.as_slice()).collect();
        let params = GlobalRefinement {
            rounds: 3,
            ..GlobalRefinement::default()
        };
        let stats = refine_poses(&refs, &mut poses, None, &params);
        let after = err(&poses);
        eprintln!("before {before:?} after {after:?} {stats:?}");
        assert_eq!(stats.rounds, 3);
        assert!(stats.matched >= 25, "{stats:?}");
        assert!(
            after.0 < 0.4 * before.0 && after.0 < 0.02,
            "translation {before:?} → {after:?}"
        );
        assert!(after.1 < 0.5 * before.1, "rotation {before:?} → {after:?}");
    }

    #[test]
    fn own_hits_are_removed_exactly() {
        let meta = GridMeta::new(40, 40, 0.025, Pose2::default());
        let own = [(20, 20), (21, 20)];
        let other = [(10, 10)];
        let all: Vec<(i64, i64)> = own.iter().chain(&other).copied().collect();
        let mut f = Field::build(meta, 0.05, 1.0, &all);
        let alone = Field::build(meta, 0.05, 1.0, &other);
        f.stamp(&own, -1.0);
        let worst = f
            .mass
            .iter()
            .zip(&alone.mass)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(worst < 1e-5, "{worst}");
    }
}
