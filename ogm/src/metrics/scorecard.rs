//! The floor-plan scorecard: is a map a floor plan of the truth `T`?
//!
//! Each score names the SLAM error it exposes. All distances are Euclidean in cells on the map's
//! own grid, from exact distance transforms ([`distance_transform_sq`]).
//! * **wall F1 @k** (k = 1, 2): precision is the share of occupied cells within k of a true wall
//!   (an occupied cell of `T`); recall is the share of true walls *near what the input observed*
//!   (within [`OBSERVED_RADIUS`] of a cell the input knows) with an occupied cell within k, so
//!   rooms the robot never saw do not count against it.
//! * **false walls**: the share of occupied cells farther than [`FALSE_RADIUS`] from every true
//!   wall: furniture, specks and ghost walls of drift.
//! * **leak**: the share of free cells farther than [`FALSE_RADIUS`] from `T`'s free space: rays
//!   through glass and drifted free space.
//! * **free recall (hull)**: the share of `T`'s free cells inside the convex hull of the input's
//!   known cells that are free: how much of an incompletely observed area is filled.
//!
//! Zero denominators follow the module's rule: a share of nothing is perfect (1 for precision,
//! recall and free recall; 0 for the false-wall and leak shares).
use serde::{Deserialize, Serialize};

use super::{MetricsError, distance_transform_sq};
use crate::{Cell, Grid, TrinaryGrid};

/// A true wall counts for recall when a cell the input knows lies within this many cells.
pub const OBSERVED_RADIUS: f64 = 3.0;
/// Occupied (free) cells farther than this from a true wall (true free space) are false.
pub const FALSE_RADIUS: f64 = 2.0;

/// Slack so that a tolerance of √2 accepts a diagonal neighbour despite rounding.
const EPS: f64 = 1e-9;

/// Wall agreement at one tolerance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallF1 {
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

/// The scorecard of one map against its truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scorecard {
    pub wall_f1_1: WallF1,
    pub wall_f1_2: WallF1,
    pub false_walls: f64,
    pub leak: f64,
    pub free_recall_hull: f64,
}

impl Scorecard {
    /// The score a SLAM error is judged by, by the error's name (`wall_f1_1`, `wall_f1_2`,
    /// `false_walls`, `leak`, `free_recall_hull`), with whether higher is better.
    pub fn get(&self, key: &str) -> Option<(f64, bool)> {
        Some(match key {
            "wall_f1_1" => (self.wall_f1_1.f1, true),
            "wall_f1_2" => (self.wall_f1_2.f1, true),
            "false_walls" => (self.false_walls, false),
            "leak" => (self.leak, false),
            "free_recall_hull" => (self.free_recall_hull, true),
            _ => return None,
        })
    }

    /// Element-wise `self + k · other`, for means over samples.
    pub fn add_scaled(&mut self, o: &Scorecard, k: f64) {
        for (a, b) in [
            (&mut self.wall_f1_1, &o.wall_f1_1),
            (&mut self.wall_f1_2, &o.wall_f1_2),
        ] {
            a.precision += k * b.precision;
            a.recall += k * b.recall;
            a.f1 += k * b.f1;
        }
        self.false_walls += k * o.false_walls;
        self.leak += k * o.leak;
        self.free_recall_hull += k * o.free_recall_hull;
    }
}

/// Score `pred` (the input itself, or a cleaned output) against the truth, judging recall and
/// hull fill by what `input` observed. All three grids must have the same size.
pub fn scorecard(
    pred: &TrinaryGrid,
    input: &TrinaryGrid,
    truth: &TrinaryGrid,
) -> Result<Scorecard, MetricsError> {
    super::check_size("the prediction", pred, truth)?;
    super::check_size("the input", input, truth)?;
    let occ = |g: &TrinaryGrid| g.map(|&c| c == Cell::Occupied);
    let (pred_occ, true_occ) = (occ(pred), occ(truth));
    let to_true_wall = distance_transform_sq(&true_occ);
    let to_pred_wall = distance_transform_sq(&pred_occ);
    let to_true_free = distance_transform_sq(&truth.map(|&c| c == Cell::Free));
    let to_known = distance_transform_sq(&input.map(|&c| c != Cell::Unknown));
    let observed = |i: usize| to_known[i] <= OBSERVED_RADIUS * OBSERVED_RADIUS + EPS;

    let wall_f1 = |k: f64| {
        let k2 = k * k + EPS;
        let precision = share(pred_occ.data(), |i| to_true_wall[i] <= k2, 1.0);
        let recall = share_where(
            |i| true_occ.data()[i] && observed(i),
            |i| to_pred_wall[i] <= k2,
            truth.data().len(),
            1.0,
        );
        WallF1 {
            precision,
            recall,
            f1: harmonic(precision, recall),
        }
    };
    let far2 = FALSE_RADIUS * FALSE_RADIUS + EPS;
    let hull = convex_hull_mask(input);
    let p = pred.data();
    Ok(Scorecard {
        wall_f1_1: wall_f1(1.0),
        wall_f1_2: wall_f1(2.0),
        false_walls: 1.0 - share(pred_occ.data(), |i| to_true_wall[i] <= far2, 1.0),
        leak: share_where(
            |i| p[i] == Cell::Free,
            |i| to_true_free[i] > far2,
            p.len(),
            0.0,
        ),
        free_recall_hull: share_where(
            |i| truth.data()[i] == Cell::Free && hull.data()[i],
            |i| p[i] == Cell::Free,
            p.len(),
            1.0,
        ),
    })
}

/// The share of `set` cells that pass `hit`; `empty` when the set is empty.
fn share(set: &[bool], hit: impl Fn(usize) -> bool, empty: f64) -> f64 {
    share_where(|i| set[i], hit, set.len(), empty)
}

/// The share of cells `0..len` in `set` that pass `hit`; `empty` when the set is empty.
fn share_where(
    set: impl Fn(usize) -> bool,
    hit: impl Fn(usize) -> bool,
    len: usize,
    empty: f64,
) -> f64 {
    let (mut n, mut k) = (0u64, 0u64);
    for i in (0..len).filter(|&i| set(i)) {
        n += 1;
        k += u64::from(hit(i));
    }
    if n == 0 { empty } else { k as f64 / n as f64 }
}

fn harmonic(p: f64, r: f64) -> f64 {
    if p + r > 0.0 {
        2.0 * p * r / (p + r)
    } else {
        0.0
    }
}

/// Cells whose centres lie inside (or on) the convex hull of the known cells' centres.
pub fn convex_hull_mask(g: &TrinaryGrid) -> Grid<bool> {
    let (w, h) = (g.width(), g.height());
    // Only the leftmost and rightmost known cell of each row can be hull vertices.
    let mut pts: Vec<(f64, f64)> = Vec::new();
    for y in 0..h {
        let row = &g.data()[y * w..(y + 1) * w];
        let first = row.iter().position(|&c| c != Cell::Unknown);
        let last = row.iter().rposition(|&c| c != Cell::Unknown);
        if let (Some(a), Some(b)) = (first, last) {
            pts.push((a as f64, y as f64));
            if b != a {
                pts.push((b as f64, y as f64));
            }
        }
    }
    let hull = monotone_chain(pts);
    let mut out = g.map(|_| false);
    for y in 0..h {
        if let Some((x0, x1)) = hull_row_span(&hull, y as f64) {
            let a = (x0 - EPS).ceil().max(0.0) as usize;
            let b = (x1 + EPS).floor();
            if b < 0.0 {
                continue;
            }
            let b = (b as usize).min(w.saturating_sub(1));
            for x in a..=b {
                out.data_mut()[y * w + x] = true;
            }
        }
    }
    out
}

/// Andrew's monotone chain: the hull's vertices counter-clockwise (collinear points dropped).
fn monotone_chain(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    for pass in [false, true] {
        let start = hull.len();
        let it: Box<dyn Iterator<Item = &(f64, f64)>> = if pass {
            Box::new(pts.iter().rev())
        } else {
            Box::new(pts.iter())
        };
        for &p in it {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The x-interval of a convex polygon (or a point or segment) on the line at height `y`.
fn hull_row_span(hull: &[(f64, f64)], y: f64) -> Option<(f64, f64)> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let n = hull.len();
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        if (a.1 - y).abs() <= EPS {
            lo = lo.min(a.0);
            hi = hi.max(a.0);
        }
        let (ylo, yhi) = (a.1.min(b.1), a.1.max(b.1));
        if ylo < y && y < yhi {
            let x = a.0 + (y - a.1) * (b.0 - a.0) / (b.1 - a.1);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}
