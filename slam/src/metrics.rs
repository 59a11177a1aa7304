//! SLAM accuracy metrics.
//!
//! * [`relations_error`]: Kümmerle et al. 2009 relative error, computed as Cartographer's
//!   `compute_relations_metrics`: for a relation (t1, t2, expected) `E = (P1⁻¹·P2)·expected⁻¹`,
//!   reported as mean ± std (n−1) of |t(E)| (m), |t(E)|² (m²), |angle(E)| (°) and its square.
//! * [`ate`]: absolute trajectory error after the closed-form SE(2) alignment (Umeyama/Horn,
//!   no scale) of the estimate onto the reference, over timestamp-associated pairs.
//! * [`map_vs_truth`]: a map scored against a true map of another frame (e.g. the plan a
//!   simulated survey drove through), placed with the ATE's alignment.
use std::path::Path;

use ogm::metrics::{MapMetrics, MetricsOptions, compare, known_mask};
use ogm::{Cell, Pose2, TrinaryGrid, wrap_angle};

use crate::trajectory::Trajectory;

#[derive(Debug, thiserror::Error)]
pub enum SlamMetricsError {
    /// The file could not be read, or a line did not parse.
    #[error(transparent)]
    File(#[from] crate::FileError),
    #[error(
        "no relation has both timestamps in the trajectory (offset {offset} s, tolerance {tolerance} s)"
    )]
    NoMatches { offset: f64, tolerance: f64 },
    #[error("fewer than 2 timestamps match between the trajectories (tolerance {tolerance} s)")]
    TooFewPairs { tolerance: f64 },
    #[error("scoring the map: {0}")]
    Map(#[from] ogm::metrics::MetricsError),
}

/// One ground-truth relation: the pose at `t2` in the frame of the pose at `t1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relation {
    pub t1: f64,
    pub t2: f64,
    pub relative: Pose2,
}

/// Read a relations file: `t1 t2 x y z roll pitch yaw` per line (`#` comments allowed). z, roll
/// and pitch must be 0 for planar data.
pub fn read_relations(path: &Path) -> Result<Vec<Relation>, SlamMetricsError> {
    let text = std::fs::read_to_string(path).map_err(|source| crate::FileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let err = |message: String| {
            SlamMetricsError::from(crate::FileError::Line {
                path: path.to_path_buf(),
                line: i + 1,
                message,
            })
        };
        let nums: Result<Vec<f64>, _> = l.split_whitespace().map(str::parse::<f64>).collect();
        let nums = nums.map_err(|_| err(format!("expected numbers, found {l:?}")))?;
        if nums.len() != 8 {
            return Err(err(format!(
                "expected 8 fields (t1 t2 x y z roll pitch yaw), found {}",
                nums.len()
            )));
        }
        if nums.iter().any(|v| !v.is_finite()) {
            return Err(err("non-finite value".into()));
        }
        if nums[4].abs() > 1e-9 || nums[5].abs() > 1e-9 || nums[6].abs() > 1e-9 {
            return Err(err(
                "z, roll and pitch must be 0 for a planar relation".into()
            ));
        }
        out.push(Relation {
            t1: nums[0],
            t2: nums[1],
            relative: Pose2::new(nums[2], nums[3], nums[7]),
        });
    }
    Ok(out)
}

/// Mean and sample standard deviation (n−1; 0 for a single value).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
}

impl MeanStd {
    pub fn of(v: &[f64]) -> MeanStd {
        if v.is_empty() {
            return MeanStd::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)
        } else {
            0.0
        };
        MeanStd {
            mean,
            std: var.sqrt(),
        }
    }
}

impl std::fmt::Display for MeanStd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = f.precision().unwrap_or(4);
        write!(f, "{:.p$} ± {:.p$}", self.mean, self.std)
    }
}

/// The relation metric over the relations whose both ends are in the trajectory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RelationsReport {
    /// Relations scored / relations in the file.
    pub matched: usize,
    pub total: usize,
    /// |t(E)| in metres.
    pub abs_trans: MeanStd,
    /// |t(E)|² in m².
    pub sq_trans: MeanStd,
    /// |angle(E)| in degrees.
    pub abs_rot_deg: MeanStd,
    /// angle(E)² in deg².
    pub sq_rot_deg: MeanStd,
}

/// The error of one matched relation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelationError {
    /// Trajectory indices of the two ends. Equal when both stamps resolve to the same pose:
    /// then the trajectory measures the identity whatever the estimate, and the error is the
    /// relation's own length (16 of the 127 Intel relations on the gfs log are such pairs).
    pub i: usize,
    pub j: usize,
    /// |t(E)| in metres.
    pub trans: f64,
    /// |angle(E)| in degrees.
    pub rot_deg: f64,
}

/// Per-relation errors of `traj` on `relations` (same matching as [`relations_error`]).
pub fn relation_errors(
    relations: &[Relation],
    traj: &Trajectory,
    offset: f64,
    tolerance: f64,
) -> Vec<RelationError> {
    let mut out = Vec::new();
    for rel in relations {
        let (Some((i, p1)), Some((j, p2))) = (
            traj.at(rel.t1 - offset, tolerance),
            traj.at(rel.t2 - offset, tolerance),
        ) else {
            continue;
        };
        let e = p1.inverse().compose(&p2).compose(&rel.relative.inverse());
        out.push(RelationError {
            i,
            j,
            trans: e.x.hypot(e.y),
            rot_deg: e.yaw.abs().to_degrees(),
        });
    }
    out
}

impl RelationsReport {
    /// Statistics of a set of per-relation errors (`total` = relations in the file).
    pub fn from_errors(errors: &[RelationError], total: usize) -> RelationsReport {
        let t: Vec<f64> = errors.iter().map(|e| e.trans).collect();
        let r: Vec<f64> = errors.iter().map(|e| e.rot_deg).collect();
        let sq = |v: &[f64]| v.iter().map(|x| x * x).collect::<Vec<_>>();
        RelationsReport {
            matched: t.len(),
            total,
            abs_trans: MeanStd::of(&t),
            sq_trans: MeanStd::of(&sq(&t)),
            abs_rot_deg: MeanStd::of(&r),
            sq_rot_deg: MeanStd::of(&sq(&r)),
        }
    }
}

/// Score `traj` on `relations`: relation stamps are matched to `trajectory stamp + offset`
/// (the trajectory's clock shifted onto the relations' clock) within `tolerance` seconds.
pub fn relations_error(
    relations: &[Relation],
    traj: &Trajectory,
    offset: f64,
    tolerance: f64,
) -> Result<RelationsReport, SlamMetricsError> {
    let errors = relation_errors(relations, traj, offset, tolerance);
    if errors.is_empty() {
        return Err(SlamMetricsError::NoMatches { offset, tolerance });
    }
    Ok(RelationsReport::from_errors(&errors, relations.len()))
}

/// Absolute trajectory error after SE(2) alignment.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AteReport {
    pub pairs: usize,
    /// `reference_from_estimate`: applied to the estimate before measuring.
    pub alignment: Pose2,
    pub rmse: f64,
    pub mean: f64,
    pub median: f64,
    /// Population standard deviation (as evo prints it).
    pub std: f64,
    pub max: f64,
    /// RMSE of the heading error after alignment, degrees.
    pub rot_rmse_deg: f64,
}

/// Closed-form rigid 2-D alignment (Umeyama without scale): the `b_from_a` minimising
/// Σ |b_i − T·a_i|².
pub fn align_se2(a: &[(f64, f64)], b: &[(f64, f64)]) -> Pose2 {
    let n = a.len().min(b.len()).max(1) as f64;
    let ca = a
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    let cb = b
        .iter()
        .fold((0.0, 0.0), |s, p| (s.0 + p.0 / n, s.1 + p.1 / n));
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (p, q) in a.iter().zip(b) {
        let (ax, ay) = (p.0 - ca.0, p.1 - ca.1);
        let (bx, by) = (q.0 - cb.0, q.1 - cb.1);
        sxx += ax * bx + ay * by;
        sxy += ax * by - ay * bx;
    }
    let yaw = sxy.atan2(sxx);
    let (s, c) = yaw.sin_cos();
    Pose2::new(
        cb.0 - (c * ca.0 - s * ca.1),
        cb.1 - (s * ca.0 + c * ca.1),
        yaw,
    )
}

/// ATE of `estimate` against `reference`, pairs associated by nearest timestamp within `tolerance`.
pub fn ate(
    estimate: &Trajectory,
    reference: &Trajectory,
    tolerance: f64,
) -> Result<AteReport, SlamMetricsError> {
    let mut pairs = Vec::new();
    for (t, p) in estimate.stamps.iter().zip(&estimate.poses) {
        if let Some((_, q)) = reference.at(*t, tolerance) {
            pairs.push((*p, q));
        }
    }
    if pairs.len() < 2 {
        return Err(SlamMetricsError::TooFewPairs { tolerance });
    }
    let a: Vec<_> = pairs.iter().map(|(p, _)| (p.x, p.y)).collect();
    let b: Vec<_> = pairs.iter().map(|(_, q)| (q.x, q.y)).collect();
    let align = align_se2(&a, &b);
    let mut err: Vec<f64> = Vec::with_capacity(pairs.len());
    let mut rot2 = 0.0;
    for (p, q) in &pairs {
        let pa = align.compose(p);
        err.push((pa.x - q.x).hypot(pa.y - q.y));
        rot2 += wrap_angle(pa.yaw - q.yaw).to_degrees().powi(2);
    }
    let n = err.len() as f64;
    let mean = err.iter().sum::<f64>() / n;
    let rmse = (err.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let std = (err.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    let max = err.iter().cloned().fold(0.0, f64::max);
    let mut sorted = err.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    Ok(AteReport {
        pairs: pairs.len(),
        alignment: align,
        rmse,
        mean,
        median,
        std,
        max,
        rot_rmse_deg: (rot2 / n).sqrt(),
    })
}

/// Scores `map` (in the estimate's frame) against `truth` (in the reference's frame) over the
/// cells the truth knows, after moving the map by `reference_from_estimate` (an
/// [`AteReport::alignment`]): the map is resampled onto the truth's cells (nearest neighbour),
/// cells outside it count as unknown. Returns the scores and the map as placed and scored.
pub fn map_vs_truth(
    map: &TrinaryGrid,
    truth: &TrinaryGrid,
    reference_from_estimate: &Pose2,
    opts: &MetricsOptions,
) -> Result<(MapMetrics, TrinaryGrid), SlamMetricsError> {
    let placed = map.resampled(
        *truth.meta(),
        &reference_from_estimate.inverse(),
        Cell::Unknown,
    );
    let metrics = compare(&placed, truth, Some(&known_mask(truth)), opts)?;
    Ok((metrics, placed))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_path() -> Trajectory {
        // A 4 m × 4 m loop, 1 pose per metre, heading along the path.
        let mut v = Vec::new();
        let mut p = Pose2::default();
        let mut t = 0.0;
        for side in 0..4 {
            for _ in 0..4 {
                v.push((t, p));
                p = p.compose(&Pose2::new(1.0, 0.0, 0.0));
                t += 1.0;
            }
            let _ = side;
            p = p.compose(&Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        }
        Trajectory::new(v)
    }

    fn relations_of(t: &Trajectory, pairs: &[(usize, usize)]) -> Vec<Relation> {
        pairs
            .iter()
            .map(|&(i, j)| Relation {
                t1: t.stamps[i] + 100.0,
                t2: t.stamps[j] + 100.0,
                relative: t.poses[i].inverse().compose(&t.poses[j]),
            })
            .collect()
    }

    #[test]
    fn perfect_trajectory_scores_zero() {
        let gt = square_path();
        let rels = relations_of(&gt, &[(0, 1), (3, 9), (15, 0)]);
        let r = relations_error(&rels, &gt, 100.0, 1e-3).unwrap();
        assert_eq!(r.matched, 3);
        assert!(r.abs_trans.mean < 1e-12 && r.abs_rot_deg.mean < 1e-9);
    }

    #[test]
    fn known_errors_are_recovered() {
        let gt = square_path();
        // Estimate: every pose from index 8 on is moved by B = (0.1 m, 0, 2°) in the world frame,
        // which is the frame of pose 0 (the identity).
        let mut est = gt.clone();
        let bias = Pose2::new(0.1, 0.0, 2f64.to_radians());
        for p in est.poses.iter_mut().skip(8) {
            *p = bias.compose(p);
        }
        // (0,1): unaffected → 0. (0,9): E = (P0⁻¹·B·P9)·(P0⁻¹·P9)⁻¹ = B: 0.1 m, 2°.
        // (2,10): E = P2⁻¹·B·P2 with P2 = (2, 0, 0): t = (2cos β − 1.9, 2 sin β), angle β.
        let rels = relations_of(&gt, &[(0, 1), (0, 9), (2, 10)]);
        let r = relations_error(&rels, &est, 100.0, 1e-3).unwrap();
        let b = 2f64.to_radians();
        let t = [0.0, 0.1, (2.0 * b.cos() - 1.9).hypot(2.0 * b.sin())];
        let mean = t.iter().sum::<f64>() / 3.0;
        let std = (t.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 2.0).sqrt();
        assert!((r.abs_trans.mean - mean).abs() < 1e-9, "{:?}", r.abs_trans);
        assert!((r.abs_trans.std - std).abs() < 1e-9);
        assert!(
            (r.abs_rot_deg.mean - 4.0 / 3.0).abs() < 1e-9,
            "{:?}",
            r.abs_rot_deg
        );
        let sq_mean = t.iter().map(|x| x * x).sum::<f64>() / 3.0;
        assert!((r.sq_trans.mean - sq_mean).abs() < 1e-9);
        assert!((r.sq_rot_deg.mean - 8.0 / 3.0).abs() < 1e-9);
        // Unmatched stamps are skipped, not guessed.
        let mut far = rels.clone();
        far[0].t1 += 0.5;
        assert_eq!(relations_error(&far, &est, 100.0, 1e-3).unwrap().matched, 2);
        assert!(relations_error(&rels, &est, 0.0, 1e-3).is_err());
    }

    #[test]
    fn ate_undoes_a_rigid_motion_and_measures_noise() {
        let gt = square_path();
        let motion = Pose2::new(3.0, -2.0, 0.8);
        let mut est = gt.clone();
        for (i, p) in est.poses.iter_mut().enumerate() {
            // ±5 cm alternating lateral noise in the world frame, then a rigid motion.
            let s = if i % 2 == 0 { 0.05 } else { -0.05 };
            let noisy = Pose2::new(p.x, p.y + s, p.yaw);
            *p = motion.compose(&noisy);
        }
        let r = ate(&est, &gt, 1e-3).unwrap();
        assert_eq!(r.pairs, 16);
        // The rigid motion is undone exactly; the alternating ±5 cm has zero mean so the
        // optimum leaves it in place (up to the tiny rotation it induces).
        assert!((r.rmse - 0.05).abs() < 2e-3, "{r:?}");
        assert!((r.alignment.compose(&motion).yaw).abs() < 1e-2);
        let exact = ate(&gt, &gt, 1e-3).unwrap();
        assert!(exact.rmse < 1e-12 && exact.rot_rmse_deg < 1e-9);
    }

    #[test]
    fn relations_file_parsing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.relations");
        std::fs::write(
            &p,
            "# t1 t2 x y z roll pitch yaw\n976052905.167303 976052911.885496 -0.056990 -0.128430 0 0 0 -1.682210\n",
        )
        .unwrap();
        let r = read_relations(&p).unwrap();
        assert_eq!(r[0].relative, Pose2::new(-0.05699, -0.12843, -1.68221));
        std::fs::write(&p, "1 2 3 4 5 6 7\n").unwrap();
        let e = read_relations(&p).unwrap_err().to_string();
        assert!(
            e.contains("r.relations:1:") && e.contains("expected 8 fields"),
            "{e}"
        );
    }

    /// The evaluator anchor of real_data.md §1.4: GMapping's corrected Intel poses score
    /// 0.0720 ± 0.0946 m and 1.533 ± 4.644° on the 127 matchable relations.
    #[test]
    fn intel_corrected_poses_reproduce_the_anchor_if_present() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/real/carmen");
        let (log, rel) = (root.join("intel.gfs.log"), root.join("intel.relations"));
        if !log.exists() || !rel.exists() {
            eprintln!("skipping: {} not found", root.display());
            return;
        }
        let traj = Trajectory::read(&log).unwrap();
        let rels = read_relations(&rel).unwrap();
        let r = relations_error(&rels, &traj, crate::INTEL_GFS_TO_UNIX, 0.006).unwrap();
        assert_eq!(r.matched, 127);
        assert!((r.abs_trans.mean - 0.0720).abs() < 5e-4, "{r:?}");
        assert!((r.abs_trans.std - 0.0946).abs() < 5e-4, "{r:?}");
        assert!((r.abs_rot_deg.mean - 1.533).abs() < 5e-3, "{r:?}");
    }
    #[test]
    fn map_vs_truth_places_the_map_with_the_alignment() {
        use ogm::{Cell, GridMeta, TrinaryGrid};
        // Truth: a 3 × 2 m room (free) with a one-cell wall ring, at 0.1 m, in a 5 × 4 m grid.
        let meta = GridMeta::new(50, 40, 0.1, Pose2::new(-1.0, -1.0, 0.0));
        let mut truth = TrinaryGrid::new(meta, Cell::Unknown);
        for iy in 0..40 {
            for ix in 0..50 {
                let (x, y) = meta.cell_center(ix, iy);
                let inside = |m: f64| x > -m && x < 3.0 + m && y > -m && y < 2.0 + m;
                if inside(0.0) {
                    truth.set(ix, iy, Cell::Free);
                } else if inside(0.1) {
                    truth.set(ix, iy, Cell::Occupied);
                }
            }
        }
        // The map is the truth seen from a frame turned a quarter and shifted: map point m is
        // world point `world_from_map · m`.
        let world_from_map = Pose2::new(6.0, -3.0, std::f64::consts::FRAC_PI_2);
        let map_meta = GridMeta::new(40, 50, 0.1, Pose2::new(2.0, 2.0, 0.0));
        let map = truth.resampled(map_meta, &world_from_map, Cell::Unknown);
        let opts = MetricsOptions::default();
        let (placed, _) = map_vs_truth(&map, &truth, &world_from_map, &opts).unwrap();
        assert!(placed.free.iou > 0.99, "{:?}", placed.free);
        assert!(placed.occupied.iou > 0.95, "{:?}", placed.occupied);
        assert!(placed.boundary.f1 > 0.99, "{:?}", placed.boundary);
        // Without the alignment the same map scores badly.
        let (unplaced, _) = map_vs_truth(&map, &truth, &Pose2::default(), &opts).unwrap();
        assert!(unplaced.free.iou < 0.05, "{:?}", unplaced.free);
    }
}
