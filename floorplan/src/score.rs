//! Scores of a vector plan against a true free-space polygon: polygon IoU, wall-segment F1
//! (a predicted wall matches a true edge within a distance and an angle), corner F1 and the
//! room-count error. Matches are one to one, closest pairs first.
use geo::{Area, BooleanOps, MultiPolygon};

use crate::segments::dist;
use crate::truth::Truth;
use crate::{VectorPlan, Wall};

/// Tolerances of the scores.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoreParams {
    /// A wall matches a true edge when every end of each lies within this of the other.
    pub wall_dist_m: f64,
    pub wall_angle_deg: f64,
    pub corner_dist_m: f64,
    /// Walls and edges shorter than this are not scored (they would match anything near them).
    pub min_wall_m: f64,
}

impl Default for ScoreParams {
    fn default() -> Self {
        ScoreParams {
            wall_dist_m: 0.10,
            wall_angle_deg: 5.0,
            corner_dist_m: 0.10,
            min_wall_m: 0.10,
        }
    }
}

/// Precision, recall and F1 of one matching.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct F1 {
    pub predicted: usize,
    pub truth: usize,
    pub matched: usize,
}

impl F1 {
    pub fn precision(&self) -> f64 {
        ratio(self.matched, self.predicted)
    }
    pub fn recall(&self) -> f64 {
        ratio(self.matched, self.truth)
    }
    pub fn f1(&self) -> f64 {
        ratio(2 * self.matched, self.predicted + self.truth)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 1.0 } else { a as f64 / b as f64 }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    pub iou: f64,
    pub walls: F1,
    pub corners: F1,
    pub rooms_predicted: usize,
    pub rooms_true: Option<usize>,
}

impl Scores {
    /// Predicted minus true room count, where the truth knows it.
    pub fn room_count_error(&self) -> Option<i64> {
        self.rooms_true
            .map(|t| self.rooms_predicted as i64 - t as i64)
    }
}

pub fn iou(a: &MultiPolygon<f64>, b: &MultiPolygon<f64>) -> f64 {
    let union = a.union(b).unsigned_area();
    if union <= 0.0 {
        return if a.unsigned_area() == 0.0 && b.unsigned_area() == 0.0 {
            1.0
        } else {
            0.0
        };
    }
    a.intersection(b).unsigned_area() / union
}

fn on_border(p: [f64; 2], w: &[f64; 4], eps: f64) -> bool {
    (p[0] - w[0]).abs() <= eps
        || (p[0] - w[2]).abs() <= eps
        || (p[1] - w[1]).abs() <= eps
        || (p[1] - w[3]).abs() <= eps
}

/// HouseExpo's polygons chamfer every corner by 1 cm and carry 1–2 cm jogs; no plan reader
/// counts those as walls or corners, so walls and corners are scored on the polygon simplified
/// by this much (Douglas–Peucker, metres), well under the 10 cm tolerances.
pub const TRUTH_SIMPLIFY_M: f64 = 0.03;

fn simplified(t: &Truth) -> MultiPolygon<f64> {
    use geo::Simplify;
    t.free.simplify(TRUTH_SIMPLIFY_M)
}

/// The true polygon's edges (simplified), less those along the window's border (where the
/// crop, not a wall, ends).
pub fn truth_walls(t: &Truth) -> Vec<Wall> {
    let mut out = Vec::new();
    let eps = 1e-6;
    for p in &simplified(t).0 {
        for ring in std::iter::once(p.exterior()).chain(p.interiors()) {
            for l in ring.lines() {
                let (a, b) = ([l.start.x, l.start.y], [l.end.x, l.end.y]);
                let along_border = [(0, 0), (0, 2), (1, 1), (1, 3)].iter().any(|&(axis, k)| {
                    (a[axis] - t.window[k]).abs() <= eps && (b[axis] - t.window[k]).abs() <= eps
                });
                if !along_border {
                    out.push(Wall { a, b });
                }
            }
        }
    }
    out
}

/// The true polygon's corners (simplified, turning by more than 5°), less those on the
/// window's border.
pub fn truth_corners(t: &Truth) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for p in &simplified(t).0 {
        for ring in std::iter::once(p.exterior()).chain(p.interiors()) {
            let pts: Vec<[f64; 2]> = ring.coords().map(|c| [c.x, c.y]).collect();
            let n = pts.len().saturating_sub(1);
            for i in 0..n {
                let (a, b, c) = (pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]);
                let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]);
                let turn = (u[0] * v[1] - u[1] * v[0])
                    .atan2(u[0] * v[0] + u[1] * v[1])
                    .abs();
                if turn > 5f64.to_radians() && !on_border(b, &t.window, 1e-6) {
                    out.push(b);
                }
            }
        }
    }
    out
}

fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

/// Hausdorff distance between two segments (the farthest end from the other segment).
fn segment_hausdorff(p: &Wall, q: &Wall) -> f64 {
    point_segment(p.a, q.a, q.b)
        .max(point_segment(p.b, q.a, q.b))
        .max(point_segment(q.a, p.a, p.b))
        .max(point_segment(q.b, p.a, p.b))
}

fn undirected_angle(p: &Wall, q: &Wall) -> f64 {
    let a = (p.b[1] - p.a[1]).atan2(p.b[0] - p.a[0]);
    let b = (q.b[1] - q.a[1]).atan2(q.b[0] - q.a[0]);
    let d = (a - b).rem_euclid(std::f64::consts::PI);
    d.min(std::f64::consts::PI - d)
}

/// One-to-one greedy matching of candidate pairs `(cost, i, j)`, cheapest first.
fn greedy(mut pairs: Vec<(f64, usize, usize)>, n: usize, m: usize) -> usize {
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut used_i, mut used_j) = (vec![false; n], vec![false; m]);
    let mut matched = 0;
    for (_, i, j) in pairs {
        if !used_i[i] && !used_j[j] {
            used_i[i] = true;
            used_j[j] = true;
            matched += 1;
        }
    }
    matched
}

pub fn wall_f1(pred: &[Wall], truth: &[Wall], p: &ScoreParams) -> F1 {
    let keep = |w: &&Wall| w.length() >= p.min_wall_m;
    let pred: Vec<&Wall> = pred.iter().filter(keep).collect();
    let truth: Vec<&Wall> = truth.iter().filter(keep).collect();
    let mut pairs = Vec::new();
    for (i, a) in pred.iter().enumerate() {
        for (j, b) in truth.iter().enumerate() {
            if undirected_angle(a, b) > p.wall_angle_deg.to_radians() {
                continue;
            }
            let h = segment_hausdorff(a, b);
            if h <= p.wall_dist_m {
                pairs.push((h, i, j));
            }
        }
    }
    F1 {
        predicted: pred.len(),
        truth: truth.len(),
        matched: greedy(pairs, pred.len(), truth.len()),
    }
}

pub fn corner_f1(pred: &[[f64; 2]], truth: &[[f64; 2]], tol: f64) -> F1 {
    let mut pairs = Vec::new();
    for (i, &a) in pred.iter().enumerate() {
        for (j, &b) in truth.iter().enumerate() {
            let d = dist(a, b);
            if d <= tol {
                pairs.push((d, i, j));
            }
        }
    }
    F1 {
        predicted: pred.len(),
        truth: truth.len(),
        matched: greedy(pairs, pred.len(), truth.len()),
    }
}

/// All scores of `plan` against `truth`.
pub fn score(plan: &VectorPlan, truth: &Truth, p: &ScoreParams) -> Scores {
    let pred = MultiPolygon::new(plan.free.clone());
    Scores {
        iou: iou(&pred, &truth.free),
        walls: wall_f1(&plan.walls, &truth_walls(truth), p),
        corners: corner_f1(&plan.corners, &truth_corners(truth), p.corner_dist_m),
        rooms_predicted: plan.rooms.len(),
        rooms_true: truth.rooms,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geo::{Coord, LineString, Polygon};

    fn square(x0: f64, s: f64) -> MultiPolygon<f64> {
        let c = |x, y| Coord { x, y };
        MultiPolygon::new(vec![Polygon::new(
            LineString::new(vec![
                c(x0, 0.0),
                c(x0 + s, 0.0),
                c(x0 + s, s),
                c(x0, s),
                c(x0, 0.0),
            ]),
            vec![],
        )])
    }

    #[test]
    fn iou_of_shifted_squares() {
        assert!((iou(&square(0.0, 2.0), &square(0.0, 2.0)) - 1.0).abs() < 1e-12);
        // Overlap 1 × 2 of a union 3 × 2.
        assert!((iou(&square(0.0, 2.0), &square(1.0, 2.0)) - 1.0 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn walls_match_within_distance_and_angle_only() {
        let t = [Wall {
            a: [0.0, 0.0],
            b: [2.0, 0.0],
        }];
        let p = ScoreParams::default();
        let near = [Wall {
            a: [0.05, 0.05],
            b: [1.95, 0.06],
        }];
        assert_eq!(wall_f1(&near, &t, &p).matched, 1);
        let far = [Wall {
            a: [0.0, 0.15],
            b: [2.0, 0.15],
        }];
        assert_eq!(wall_f1(&far, &t, &p).matched, 0);
        // 0.1 m rise over 2 m is 2.9°: matches; the same rise over 0.5 m (11°) does not.
        let tilted = [Wall {
            a: [0.0, 0.0],
            b: [2.0, 0.1],
        }];
        assert_eq!(wall_f1(&tilted, &t, &p).matched, 1);
        let short_t = [Wall {
            a: [0.0, 0.0],
            b: [0.5, 0.0],
        }];
        let steep = [Wall {
            a: [0.0, 0.0],
            b: [0.5, 0.1],
        }];
        assert_eq!(wall_f1(&steep, &short_t, &p).matched, 0);
        // One to one: two copies of a wall match it once.
        let f = wall_f1(&[near[0], near[0]], &t, &p);
        assert_eq!((f.matched, f.predicted, f.truth), (1, 2, 1));
        assert!((f.f1() - 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn corners_on_the_window_border_are_not_scored() {
        let t = Truth {
            free: square(0.0, 2.0),
            window: [0.0, 0.0, 2.0, 4.0],
            rooms: None,
            resolution: None,
        };
        // x = 0, y = 0 and x = 2 are the window's border: only (2, 2)... lies on x = 2 too.
        assert!(truth_corners(&t).is_empty());
        // Edges along the border are not walls; the top edge (y = 2) is.
        let w = truth_walls(&t);
        assert_eq!(w.len(), 1);
        assert!((w[0].a[1] - 2.0).abs() < 1e-12 && (w[0].b[1] - 2.0).abs() < 1e-12);
    }
}
