//! Map metrics: per-class IoU / precision / recall / F1 and a wall boundary F1 with a tolerance.
//!
//! Conventions (also in the README):
//! * Only cells where the optional mask is `true` are scored (all cells without a mask). Ground
//!   truth Unknown cells are scored like any other: a predicted Free cell over true Unknown is a
//!   false positive of Free. Pass [`known_mask`]`(truth)` to score only cells the truth knows.
//! * Zero denominators: a score whose class (or boundary) is absent from both prediction and truth
//!   in the scored cells is **1** (perfect agreement on "nothing there"); any other zero
//!   denominator gives **0** (e.g. precision when nothing is predicted but the truth has some).
//! * Boundary cells are Occupied cells with a 4-neighbour (up/down/left/right) that is Free, both
//!   inside the grid; the neighbour need not be in the mask, the boundary cell itself must be. A
//!   predicted boundary cell is matched if a true boundary cell lies within `tolerance` cells in
//!   **Euclidean** distance between cell centres (`d ≤ tolerance`), and vice versa for recall.
//!   Distances come from an exact Euclidean distance transform (Felzenszwalb–Huttenlocher),
//!   O(cells), not from pairwise comparison.
//!
//! [`scorecard`] holds the floor-plan scorecard (wall F1 at 1 and 2 cells, false walls, leak,
//! free recall in the input's hull) that `ganslam eval` reports per SLAM error.
pub mod scorecard;
pub mod ssim;

pub use scorecard::{Scorecard, WallF1};

use serde::{Deserialize, Serialize};

use crate::{Cell, Grid, TrinaryGrid};

/// Why two grids cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricsError {
    #[error("{what} is {w}×{h} cells but the ground truth is {tw}×{th}; expected the same size")]
    SizeMismatch {
        what: &'static str,
        w: usize,
        h: usize,
        tw: usize,
        th: usize,
    },
    #[error("boundary tolerance must be a finite number of cells ≥ 0, not {0}")]
    BadTolerance(f64),
}

/// Scores of one class (Occupied or Free) over the scored cells.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassScores {
    pub true_pos: u64,
    pub false_pos: u64,
    pub false_neg: u64,
    pub iou: f64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

/// Wall boundary agreement within a tolerance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundaryScores {
    /// Euclidean tolerance in cells.
    pub tolerance_cells: f64,
    /// Boundary cells in the prediction / ground truth (scored cells only).
    pub pred_cells: u64,
    pub true_cells: u64,
    /// Predicted boundary cells with a true one within tolerance, and vice versa.
    pub matched_pred: u64,
    pub matched_true: u64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

/// Everything [`compare`] measures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapMetrics {
    /// Cells scored (mask true).
    pub scored_cells: u64,
    /// Fraction of scored cells whose trinary class matches exactly.
    pub accuracy: f64,
    pub occupied: ClassScores,
    pub free: ClassScores,
    pub boundary: BoundaryScores,
}

/// Options of [`compare`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsOptions {
    /// Boundary match tolerance in cells (Euclidean). Default 1.0: a wall shifted by one cell
    /// along an axis still matches, a diagonal shift (√2) does not.
    pub boundary_tolerance_cells: f64,
}

impl Default for MetricsOptions {
    fn default() -> Self {
        MetricsOptions {
            boundary_tolerance_cells: 1.0,
        }
    }
}

/// `num / den`, or 1 when the class is absent everywhere (`empty`), or 0 for any other `den == 0`.
fn ratio(num: u64, den: u64, empty: bool) -> f64 {
    if den > 0 {
        num as f64 / den as f64
    } else if empty {
        1.0
    } else {
        0.0
    }
}

pub(crate) fn check_size<T>(
    what: &'static str,
    g: &Grid<T>,
    truth: &TrinaryGrid,
) -> Result<(), MetricsError> {
    if g.width() != truth.width() || g.height() != truth.height() {
        return Err(MetricsError::SizeMismatch {
            what,
            w: g.width(),
            h: g.height(),
            tw: truth.width(),
            th: truth.height(),
        });
    }
    Ok(())
}

/// Compare a predicted map with the ground truth of the same size.
pub fn compare(
    pred: &TrinaryGrid,
    truth: &TrinaryGrid,
    mask: Option<&Grid<bool>>,
    opts: &MetricsOptions,
) -> Result<MapMetrics, MetricsError> {
    check_size("the prediction", pred, truth)?;
    if let Some(m) = mask {
        check_size("the mask", m, truth)?;
    }
    let tol = opts.boundary_tolerance_cells;
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(MetricsError::BadTolerance(tol));
    }
    let scored = |i: usize| mask.is_none_or(|m| m.data()[i]);

    let mut n = 0u64;
    let mut same = 0u64;
    let mut counts = [[0u64; 3]; 2]; // [class][tp, fp, fn] for Occupied, Free
    for (i, (&p, &t)) in pred.data().iter().zip(truth.data()).enumerate() {
        if !scored(i) {
            continue;
        }
        n += 1;
        same += u64::from(p == t);
        for (k, class) in [Cell::Occupied, Cell::Free].into_iter().enumerate() {
            match (p == class, t == class) {
                (true, true) => counts[k][0] += 1,
                (true, false) => counts[k][1] += 1,
                (false, true) => counts[k][2] += 1,
                (false, false) => {}
            }
        }
    }
    let class = |[tp, fp, fn_]: [u64; 3]| {
        let empty = tp + fp + fn_ == 0;
        ClassScores {
            true_pos: tp,
            false_pos: fp,
            false_neg: fn_,
            iou: ratio(tp, tp + fp + fn_, empty),
            precision: ratio(tp, tp + fp, empty),
            recall: ratio(tp, tp + fn_, empty),
            f1: ratio(2 * tp, 2 * tp + fp + fn_, empty),
        }
    };

    Ok(MapMetrics {
        scored_cells: n,
        accuracy: ratio(same, n, true),
        occupied: class(counts[0]),
        free: class(counts[1]),
        boundary: boundary_f1(pred, truth, mask, tol)?,
    })
}

/// Cells the ground truth knows (not Unknown): the usual mask for scoring.
pub fn known_mask(truth: &TrinaryGrid) -> Grid<bool> {
    truth.map(|&c| c != Cell::Unknown)
}

/// Occupied cells with a Free 4-neighbour.
pub fn boundary_cells(grid: &TrinaryGrid) -> Grid<bool> {
    let (w, h) = (grid.width(), grid.height());
    let d = grid.data();
    let mut out = grid.map(|_| false);
    let o = out.data_mut();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if d[i] != Cell::Occupied {
                continue;
            }
            let free = |j: usize| d[j] == Cell::Free;
            o[i] = (x > 0 && free(i - 1))
                || (x + 1 < w && free(i + 1))
                || (y > 0 && free(i - w))
                || (y + 1 < h && free(i + w));
        }
    }
    out
}

/// Boundary precision / recall / F1 within `tolerance_cells` (Euclidean).
pub fn boundary_f1(
    pred: &TrinaryGrid,
    truth: &TrinaryGrid,
    mask: Option<&Grid<bool>>,
    tolerance_cells: f64,
) -> Result<BoundaryScores, MetricsError> {
    check_size("the prediction", pred, truth)?;
    if let Some(m) = mask {
        check_size("the mask", m, truth)?;
    }
    if !(tolerance_cells.is_finite() && tolerance_cells >= 0.0) {
        return Err(MetricsError::BadTolerance(tolerance_cells));
    }
    let restrict = |b: Grid<bool>| match mask {
        Some(m) => Grid::from_vec(
            *b.meta(),
            b.data()
                .iter()
                .zip(m.data())
                .map(|(&b, &m)| b && m)
                .collect(),
        )
        .unwrap_or(b),
        None => b,
    };
    let pb = restrict(boundary_cells(pred));
    let tb = restrict(boundary_cells(truth));
    let dt_true = distance_transform_sq(&tb);
    let dt_pred = distance_transform_sq(&pb);
    // A tiny slack so that tolerance √2 accepts a diagonal neighbour despite rounding.
    let tol2 = tolerance_cells * tolerance_cells + 1e-9;
    let count = |set: &Grid<bool>, dt: &[f64]| {
        let mut total = 0u64;
        let mut matched = 0u64;
        for (&b, &d) in set.data().iter().zip(dt) {
            if b {
                total += 1;
                matched += u64::from(d <= tol2);
            }
        }
        (total, matched)
    };
    let (pred_cells, matched_pred) = count(&pb, &dt_true);
    let (true_cells, matched_true) = count(&tb, &dt_pred);
    let empty = pred_cells == 0 && true_cells == 0;
    let precision = ratio(matched_pred, pred_cells, empty);
    let recall = ratio(matched_true, true_cells, empty);
    let f1 = if empty {
        1.0
    } else if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    Ok(BoundaryScores {
        tolerance_cells,
        pred_cells,
        true_cells,
        matched_pred,
        matched_true,
        precision,
        recall,
        f1,
    })
}

/// Stands in for "no site": far beyond any real squared distance, yet finite so the parabola
/// intersections below stay well defined.
const FAR: f64 = 1e18;

/// Exact squared Euclidean distance (in cells) from each cell to the nearest `true` cell, row-major
/// like the grid; about `1e18` where there is none. Felzenszwalb & Huttenlocher (2012), separable:
/// columns, then rows.
pub fn distance_transform_sq(sites: &Grid<bool>) -> Vec<f64> {
    let (w, h) = (sites.width(), sites.height());
    let mut d: Vec<f64> = sites
        .data()
        .iter()
        .map(|&s| if s { 0.0 } else { FAR })
        .collect();
    let n = w.max(h);
    let mut f = vec![0.0; n];
    let mut out = vec![0.0; n];
    let mut v = vec![0usize; n];
    let mut z = vec![0.0; n + 1];
    for x in 0..w {
        for y in 0..h {
            f[y] = d[y * w + x];
        }
        dt_1d(&f[..h], &mut out[..h], &mut v, &mut z);
        for y in 0..h {
            d[y * w + x] = out[y];
        }
    }
    for y in 0..h {
        let row = &mut d[y * w..(y + 1) * w];
        f[..w].copy_from_slice(row);
        dt_1d(&f[..w], &mut out[..w], &mut v, &mut z);
        row.copy_from_slice(&out[..w]);
    }
    d
}

/// 1-D squared distance transform: lower envelope of parabolas `(q − p)² + f(p)`.
fn dt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f64;
        loop {
            let p = v[k];
            let s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            // z[0] = −∞ stops the pop at k = 0.
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dist = q as f64 - p as f64;
        *dq = (dist * dist + f[p]).min(FAR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GridMeta, Pose2};

    #[test]
    fn distance_transform_matches_brute_force() {
        let (w, h) = (13, 9);
        let meta = GridMeta::new(w, h, 1.0, Pose2::default());
        // A fixed scatter of sites (a small LCG, seed 7).
        let mut s = 7u64;
        let data: Vec<bool> = (0..w * h)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 33).is_multiple_of(11)
            })
            .collect();
        let sites = Grid::from_vec(meta, data.clone()).unwrap();
        assert!(data.iter().any(|&b| b));
        let dt = distance_transform_sq(&sites);
        for (i, &got) in dt.iter().enumerate() {
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            let best = (0..w * h)
                .filter(|&j| data[j])
                .map(|j| {
                    let (a, b) = ((j % w) as i64 - x, (j / w) as i64 - y);
                    (a * a + b * b) as f64
                })
                .fold(f64::INFINITY, f64::min);
            assert_eq!(got, best, "cell {i}");
        }
    }

    #[test]
    fn distance_transform_without_sites_is_far() {
        let sites = Grid::new(GridMeta::new(4, 3, 1.0, Pose2::default()), false);
        assert!(distance_transform_sq(&sites).iter().all(|&d| d >= 1e17));
    }
}
