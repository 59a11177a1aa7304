//! Scan-to-grid matching: Cartographer's real-time correlative search (exhaustive over a small
//! window around the prior, §8.4 of slam_anchors.md) and the continuous refinement of its Ceres
//! scan matcher (Gauss–Newton on the bilinearly interpolated probability grid, tied to the prior).
// 3×3 matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]
use ogm::{Pose2, wrap_angle};
use serde::{Deserialize, Serialize};

use crate::submap::ProbabilityView;

/// Real-time correlative scan matcher settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CorrelativeParams {
    /// ± metres searched around the prior in x and y.
    pub linear_search_window: f64,
    /// ± radians searched around the prior heading.
    pub angular_search_window: f64,
    pub translation_delta_cost_weight: f64,
    pub rotation_delta_cost_weight: f64,
    /// Cap on the range used to choose the angular step (one cell of arc at this range), so a
    /// few far returns do not make the search needlessly fine.
    pub max_step_range: f64,
}

impl Default for CorrelativeParams {
    fn default() -> Self {
        CorrelativeParams {
            linear_search_window: 0.2,
            angular_search_window: 10f64.to_radians(),
            translation_delta_cost_weight: 0.1,
            rotation_delta_cost_weight: 0.1,
            max_step_range: 15.0,
        }
    }
}

/// Continuous refinement settings (Cartographer's `ceres_scan_matcher`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineParams {
    pub occupied_space_weight: f64,
    pub translation_weight: f64,
    pub rotation_weight: f64,
    pub max_iterations: usize,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            occupied_space_weight: 1.0,
            translation_weight: 10.0,
            rotation_weight: 40.0,
            max_iterations: 20,
        }
    }
}

/// The angular step of a correlative search: one grid cell of arc at the farthest point.
pub fn angular_step(points: &[(f64, f64)], resolution: f64, cap: f64) -> f64 {
    let d = points
        .iter()
        .map(|p| p.0.hypot(p.1))
        .fold(3.0 * resolution, f64::max)
        .min(cap.max(3.0 * resolution));
    0.999 * (1.0 - resolution * resolution / (2.0 * d * d)).acos()
}

/// Cell indices of `points` (sensor frame) under `world_from_sensor = (x, y, yaw)`.
pub(crate) fn discretize(
    view: &ProbabilityView,
    points: &[(f64, f64)],
    pose: &Pose2,
    out: &mut Vec<(i64, i64)>,
) {
    out.clear();
    let m = &view.meta;
    let (s, c) = pose.yaw.sin_cos();
    let inv = 1.0 / m.resolution;
    for &(px, py) in points {
        let wx = pose.x + c * px - s * py;
        let wy = pose.y + s * px + c * py;
        out.push((
            ((wx - m.origin.x) * inv).floor() as i64,
            ((wy - m.origin.y) * inv).floor() as i64,
        ));
    }
}

/// Exhaustive correlative search; returns the best pose and its score (mean probability times
/// the prior-distance penalty), or `None` without points.
pub fn correlative_match(
    view: &ProbabilityView,
    points: &[(f64, f64)],
    prior: &Pose2,
    params: &CorrelativeParams,
    outside: f32,
) -> Option<(Pose2, f64)> {
    if points.is_empty() {
        return None;
    }
    let r = view.meta.resolution;
    let dtheta = angular_step(points, r, params.max_step_range);
    let n_th = (params.angular_search_window / dtheta).ceil() as i64;
    let n_xy = (params.linear_search_window / r).ceil() as i64;
    let inv_n = 1.0 / points.len() as f64;
    let mut cells = Vec::with_capacity(points.len());
    let mut best: Option<(Pose2, f64)> = None;
    for a in -n_th..=n_th {
        let da = a as f64 * dtheta;
        let pose = Pose2::new(prior.x, prior.y, prior.yaw + da);
        discretize(view, points, &pose, &mut cells);
        for dy in -n_xy..=n_xy {
            for dx in -n_xy..=n_xy {
                let sum: f64 = cells
                    .iter()
                    .map(|&(ix, iy)| view.at(ix + dx, iy + dy, outside) as f64)
                    .sum();
                let (tx, ty) = (dx as f64 * r, dy as f64 * r);
                let cost = tx.hypot(ty) * params.translation_delta_cost_weight
                    + da.abs() * params.rotation_delta_cost_weight;
                let score = sum * inv_n * (-cost * cost).exp();
                if best.is_none_or(|b| score > b.1) {
                    best = Some((
                        Pose2::new(prior.x + tx, prior.y + ty, wrap_angle(prior.yaw + da)),
                        score,
                    ));
                }
            }
        }
    }
    best
}

/// Mean interpolated probability of `points` at `pose`.
pub fn score(view: &ProbabilityView, points: &[(f64, f64)], pose: &Pose2, outside: f32) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let m = &view.meta;
    let inv = 1.0 / m.resolution;
    let sum: f64 = points
        .iter()
        .map(|&(px, py)| {
            let (wx, wy) = pose.transform(px, py);
            view.interpolate((wx - m.origin.x) * inv, (wy - m.origin.y) * inv, outside)
                .0
        })
        .sum();
    sum / points.len() as f64
}

/// Gauss–Newton refinement: minimise Σ (w_o/√N · (1 − M(T·p)))² + w_t²‖t − t₀‖² + w_r²(θ − θ₀)²
/// over T = (x, y, θ), starting at `initial`, with the prior `target` (both usually the
/// correlative result). Returns the refined pose.
pub fn refine(
    view: &ProbabilityView,
    points: &[(f64, f64)],
    initial: &Pose2,
    target: &Pose2,
    params: &RefineParams,
    outside: f32,
) -> Pose2 {
    if points.is_empty() {
        return *initial;
    }
    let m = &view.meta;
    let inv = 1.0 / m.resolution;
    let scale = params.occupied_space_weight / (points.len() as f64).sqrt();
    let (wt, wr) = (params.translation_weight, params.rotation_weight);
    let cost_at = |p: &Pose2| -> f64 {
        let mut c = 0.0;
        for &(px, py) in points {
            let (wx, wy) = p.transform(px, py);
            let (v, _, _) =
                view.interpolate((wx - m.origin.x) * inv, (wy - m.origin.y) * inv, outside);
            c += (scale * (1.0 - v)).powi(2);
        }
        c + wt * wt * ((p.x - target.x).powi(2) + (p.y - target.y).powi(2))
            + (wr * wrap_angle(p.yaw - target.yaw)).powi(2)
    };
    let mut pose = *initial;
    let mut cost = cost_at(&pose);
    let mut lambda = 1e-6;
    for _ in 0..params.max_iterations {
        let mut h = [[0.0f64; 3]; 3];
        let mut g = [0.0f64; 3];
        let (s, c) = pose.yaw.sin_cos();
        for &(px, py) in points {
            let wx = pose.x + c * px - s * py;
            let wy = pose.y + s * px + c * py;
            let (v, dgx, dgy) =
                view.interpolate((wx - m.origin.x) * inv, (wy - m.origin.y) * inv, outside);
            let r = scale * (1.0 - v);
            let (dmx, dmy) = (dgx * inv, dgy * inv);
            let j = [
                -scale * dmx,
                -scale * dmy,
                -scale * (dmx * (-s * px - c * py) + dmy * (c * px - s * py)),
            ];
            for a in 0..3 {
                g[a] += j[a] * r;
                for b in 0..3 {
                    h[a][b] += j[a] * j[b];
                }
            }
        }
        let prior_r = [
            wt * (pose.x - target.x),
            wt * (pose.y - target.y),
            wr * wrap_angle(pose.yaw - target.yaw),
        ];
        let prior_j = [wt, wt, wr];
        for a in 0..3 {
            h[a][a] += prior_j[a] * prior_j[a];
            g[a] += prior_j[a] * prior_r[a];
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut hd = h;
            for (a, row) in hd.iter_mut().enumerate() {
                row[a] += lambda * (h[a][a] + 1e-9);
            }
            let Some(d) = solve3(&hd, &[-g[0], -g[1], -g[2]]) else {
                break;
            };
            let cand = Pose2::new(pose.x + d[0], pose.y + d[1], wrap_angle(pose.yaw + d[2]));
            let cc = cost_at(&cand);
            if cc <= cost {
                let small = d[0].abs() < 1e-5 && d[1].abs() < 1e-5 && d[2].abs() < 1e-6;
                pose = cand;
                cost = cc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = !small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    pose
}

/// Gauss–Newton information (Σ JᵀJ) of the refinement's scan term alone at `pose`, over
/// (x, y, θ) with θ turning the scan about the sensor: how sharply the grid pins each
/// direction. Along a featureless corridor its translation block is near-singular.
pub fn scan_information(
    view: &ProbabilityView,
    points: &[(f64, f64)],
    pose: &Pose2,
    occupied_space_weight: f64,
    outside: f32,
) -> [[f64; 3]; 3] {
    let mut h = [[0.0f64; 3]; 3];
    if points.is_empty() {
        return h;
    }
    let m = &view.meta;
    let inv = 1.0 / m.resolution;
    let scale = occupied_space_weight / (points.len() as f64).sqrt();
    let (s, c) = pose.yaw.sin_cos();
    for &(px, py) in points {
        let wx = pose.x + c * px - s * py;
        let wy = pose.y + s * px + c * py;
        let (_, dgx, dgy) =
            view.interpolate((wx - m.origin.x) * inv, (wy - m.origin.y) * inv, outside);
        let (dmx, dmy) = (dgx * inv, dgy * inv);
        let j = [
            scale * dmx,
            scale * dmy,
            scale * (dmx * (-s * px - c * py) + dmy * (c * px - s * py)),
        ];
        for a in 0..3 {
            for b in 0..3 {
                h[a][b] += j[a] * j[b];
            }
        }
    }
    h
}

/// Solve a 3×3 system by Cramer's rule; `None` when singular.
pub(crate) fn solve3(a: &[[f64; 3]; 3], b: &[f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if !d.is_finite() || d.abs() < 1e-300 {
        return None;
    }
    let mut x = [0.0; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut m = *a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        *xk = det(&m) / d;
    }
    Some(x)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::submap::{ScanPoints, Submap};
    use ogm::LogOddsParams;

    pub type Walls = [((f64, f64), (f64, f64))];

    /// A tiny ray caster against wall segments: the test's stand-in for a simulated laser.
    pub fn cast(walls: &Walls, pose: &Pose2, beams: usize) -> ScanPoints {
        let mut pts = ScanPoints::default();
        for i in 0..beams {
            let a = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / beams as f64;
            let (dx, dy) = ((pose.yaw + a).cos(), (pose.yaw + a).sin());
            let mut best = f64::INFINITY;
            for &((x1, y1), (x2, y2)) in walls {
                let (ex, ey) = (x2 - x1, y2 - y1);
                let den = dx * ey - dy * ex;
                if den.abs() < 1e-12 {
                    continue;
                }
                let (wx, wy) = (x1 - pose.x, y1 - pose.y);
                let t = (wx * ey - wy * ex) / den;
                let u = (wx * dy - wy * dx) / den;
                if t > 0.0 && (0.0..=1.0).contains(&u) {
                    best = best.min(t);
                }
            }
            if best < 20.0 {
                pts.hits.push((best * a.cos(), best * a.sin()));
            }
        }
        pts
    }

    /// A room with an L-shaped inner wall and a pillar, so no direction is degenerate.
    pub fn room() -> Vec<((f64, f64), (f64, f64))> {
        vec![
            ((-5.0, -4.0), (6.0, -4.0)),
            ((6.0, -4.0), (6.0, 5.0)),
            ((6.0, 5.0), (-5.0, 5.0)),
            ((-5.0, 5.0), (-5.0, -4.0)),
            ((1.0, 1.5), (3.5, 1.5)),
            ((3.5, 1.5), (3.5, 3.0)),
            ((-3.0, -2.0), (-2.5, -2.0)),
            ((-2.5, -2.0), (-2.5, -1.5)),
            ((-2.5, -1.5), (-3.0, -1.5)),
            ((-3.0, -1.5), (-3.0, -2.0)),
        ]
    }

    #[test]
    fn matcher_recovers_a_known_offset_within_a_cell() {
        let walls = room();
        let res = 0.05;
        let mut sub = Submap::new(Pose2::default(), res, LogOddsParams::default(), 2.0, 0.1);
        // Build the map from a few scans at known poses, as local SLAM would.
        for p in [
            Pose2::default(),
            Pose2::new(0.3, 0.1, 0.05),
            Pose2::new(-0.2, 0.3, -0.1),
        ] {
            for _ in 0..3 {
                sub.insert(p, cast(&walls, &p, 360));
            }
        }
        let truth = Pose2::new(0.55, -0.35, 0.12);
        let scan = cast(&walls, &truth, 360);
        // Odometry guess off by (0.13, −0.12) m and −4°.
        let guess = truth.compose(&Pose2::new(-0.13, 0.12, -4f64.to_radians()));
        let view = sub.view().clone();
        let (c, _) = correlative_match(
            &view,
            &scan.hits,
            &guess,
            &CorrelativeParams::default(),
            0.1,
        )
        .unwrap();
        assert!((c.x - truth.x).hypot(c.y - truth.y) < res * 1.5, "{c:?}");
        let f = refine(&view, &scan.hits, &c, &c, &RefineParams::default(), 0.1);
        let err = (f.x - truth.x).hypot(f.y - truth.y);
        assert!(err < res, "refined {f:?} vs {truth:?}: {err}");
        assert!(
            wrap_angle(f.yaw - truth.yaw).abs() < 0.5f64.to_radians(),
            "{f:?}"
        );
        assert!(score(&view, &scan.hits, &f, 0.1) > score(&view, &scan.hits, &guess, 0.1));
    }

    #[test]
    fn solve3_solves() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let x = solve3(&a, &[1.0, 2.0, 3.0]).unwrap();
        for (r, b) in a.iter().zip([1.0, 2.0, 3.0]) {
            assert!((r[0] * x[0] + r[1] * x[1] + r[2] * x[2] - b).abs() < 1e-12);
        }
        assert!(solve3(&[[0.0; 3]; 3], &[1.0, 1.0, 1.0]).is_none());
    }
}
