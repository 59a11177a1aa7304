//! Generalized ICP on SE(3): Levenberg–Marquardt with a left-multiplicative update (NanoGICP /
//! fast_gicp form), small_gicp's LM schedule and convergence test.
//!
//! Cost: Σ ½ eᵢᵀ Mᵢ eᵢ with eᵢ = bⱼ − T aᵢ, Mᵢ = (C_b + R C_a Rᵀ)⁻¹, bⱼ the nearest target point
//! of T aᵢ within `max_correspondence_distance`. Update `T ← [exp(ω) | v] · T`, for which the
//! residual Jacobian is `[skew(T a) | −I]`.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cov::CovCloud;

/// Registration settings. Defaults are small_gicp's (`registration_helper.hpp`,
/// `optimizer.hpp`, `termination_criteria.hpp`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GicpParams {
    /// Correspondences farther than this (metres) are rejected.
    pub max_correspondence_distance: f64,
    /// Outer (linearisation) iterations.
    pub max_iterations: usize,
    /// LM retries per iteration when a step increases the cost.
    pub max_inner_iterations: usize,
    /// Initial LM damping λ (`(H + λI) δ = −g`); λ /= factor on success, *= factor on failure.
    pub init_lambda: f64,
    pub lambda_factor: f64,
    /// Converged when |δ_rot| ≤ this (radians; small_gicp: 0.1°) …
    pub rotation_eps: f64,
    /// … and |δ_trans| ≤ this (metres).
    pub translation_eps: f64,
}

impl Default for GicpParams {
    fn default() -> Self {
        GicpParams {
            max_correspondence_distance: 1.0,
            max_iterations: 20,
            max_inner_iterations: 10,
            init_lambda: 1e-3,
            lambda_factor: 10.0,
            rotation_eps: 0.1f64.to_radians(),
            translation_eps: 1e-3,
        }
    }
}

#[derive(Clone, Debug)]
pub struct GicpResult {
    pub target_from_source: Isometry3<f64>,
    pub converged: bool,
    pub iterations: usize,
    /// Source points with a correspondence at the last linearisation.
    pub num_inliers: usize,
    /// Final cost Σ ½ eᵀMe.
    pub error: f64,
    /// Gauss–Newton Hessian at the solution (≈ information matrix, order [ω, v]).
    pub hessian: Matrix6<f64>,
}

const CHUNK: usize = 256;
const NO_MATCH: u32 = u32::MAX;

/// A source point's correspondence at the last linearisation, and what the search that found it
/// knows: the query position, its answer and a lower bound (`gap`) on the distance from the query
/// to every other target point (to every point when there was no answer).
#[derive(Clone, Copy)]
struct Corr {
    /// The target point used in the normal equations, `NO_MATCH` if none.
    target: u32,
    m: Matrix3<f64>,
    query: [f32; 3],
    /// The search's answer (before the exact distance test), `NO_MATCH` if none within range.
    nearest: u32,
    gap: f32,
}

impl Corr {
    const EMPTY: Corr = Corr {
        target: NO_MATCH,
        m: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        query: [0.0; 3],
        nearest: NO_MATCH,
        // Never reusable before the first search.
        gap: 0.0,
    };
}

/// Relative and absolute slack for the f32 arithmetic of the reuse test.
const REUSE_REL: f32 = 1e-5;
const REUSE_ABS: f32 = 1e-6;

/// Squared distance, summed as the grid sums it.
fn dist2(a: &[f32; 3], b: &[f32; 3]) -> f32 {
    (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2])
}

/// The nearest target point of `qf` within the search radius, as `target.nearest_within` would
/// answer, but without searching when the last search still decides it: if the query moved by
/// δ since, every other point is at least `gap − δ` away, so the old answer `j` stays the
/// unique nearest while `|qf − b_j| < gap − δ`, and "none within r" stays true while
/// `r < gap − δ`. After the first GICP step the pose moves by millimetres and most queries are
/// answered this way; the answers are the same as a fresh search's.
#[inline]
fn nearest_reusing(
    target: &CovCloud,
    qf: &[f32; 3],
    max_d2_f32: f32,
    max_d_f32: f32,
    c: &mut Corr,
) -> Option<usize> {
    if c.gap > 0.0 {
        let moved = dist2(qf, &c.query).sqrt() * (1.0 + REUSE_REL) + REUSE_ABS;
        let bound = c.gap - moved;
        if c.nearest == NO_MATCH {
            if max_d_f32 * (1.0 + REUSE_REL) + REUSE_ABS < bound {
                return None;
            }
        } else if let Some(b) = target.points.get(c.nearest as usize) {
            let d2 = dist2(qf, b);
            if d2.sqrt() * (1.0 + REUSE_REL) + REUSE_ABS < bound {
                return (d2 <= max_d2_f32).then_some(c.nearest as usize);
            }
        }
    }
    let (j, gap) = target.nearest_within_gap(qf, max_d2_f32);
    c.query = *qf;
    c.gap = gap;
    c.nearest = j.map_or(NO_MATCH, |j| j as u32);
    j
}

struct Lin {
    h: Matrix6<f64>,
    g: Vector6<f64>,
    e: f64,
    n: usize,
}

/// One chunk's share of the normal equations in 3×3 blocks. With J = [S | −I], S = skew(Ta):
/// JᵀMJ = [[SᵀMS, −SᵀM], [−MS, M]] and JᵀMe = [SᵀMe, −Me], so each point costs two 3×3
/// products instead of a 6×3·3×6 one.
struct Blocks {
    ww: Matrix3<f64>,
    ms: Matrix3<f64>,
    m: Matrix3<f64>,
    gw: Vector3<f64>,
    gv: Vector3<f64>,
    e: f64,
    n: usize,
}

impl Blocks {
    fn zero() -> Self {
        Blocks {
            ww: Matrix3::zeros(),
            ms: Matrix3::zeros(),
            m: Matrix3::zeros(),
            gw: Vector3::zeros(),
            gv: Vector3::zeros(),
            e: 0.0,
            n: 0,
        }
    }
}

fn v64(p: &[f32; 3]) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// `t` as a rotation matrix and translation: ~2× cheaper per point than the quaternion form.
fn rt(t: &Isometry3<f64>) -> (Matrix3<f64>, Vector3<f64>) {
    (
        t.rotation.to_rotation_matrix().into_inner(),
        t.translation.vector,
    )
}

/// Finds correspondences at `t` and builds the normal equations. Chunks are reduced in a fixed
/// order, so the result does not depend on the number of threads.
fn linearize(
    source: &CovCloud,
    target: &CovCloud,
    t: &Isometry3<f64>,
    max_d2: f64,
    corr: &mut [Corr],
) -> Lin {
    let (r, tr) = rt(t);
    let rt_ = r.transpose();
    // The f32 search radius is widened a hair; the exact f64 test below decides.
    let max_d2_f32 = (max_d2 * (1.0 + 1e-5)) as f32;
    let max_d_f32 = max_d2_f32.sqrt();
    let parts: Vec<Blocks> = source
        .points
        .par_chunks(CHUNK)
        .zip(source.covs.par_chunks(CHUNK))
        .zip(corr.par_chunks_mut(CHUNK))
        .map(|((pts, covs), cs)| {
            let mut acc = Blocks::zero();
            for ((a, ca), c) in pts.iter().zip(covs).zip(cs.iter_mut()) {
                c.target = NO_MATCH;
                let q = r * v64(a) + tr;
                let qf = [q.x as f32, q.y as f32, q.z as f32];
                let Some(j) = nearest_reusing(target, &qf, max_d2_f32, max_d_f32, c) else {
                    continue;
                };
                let (Some(b), Some(cb)) = (target.points.get(j), target.covs.get(j)) else {
                    continue;
                };
                let e = v64(b) - q;
                if e.norm_squared() > max_d2 {
                    continue;
                }
                let Some(m) = (cb + r * ca * rt_).try_inverse() else {
                    continue;
                };
                c.target = j as u32;
                c.m = m;
                let s = skew(&q);
                let ms = m * s;
                let me = m * e;
                // Sᵀ = −S.
                acc.ww -= s * ms;
                acc.ms += ms;
                acc.m += m;
                acc.gw += me.cross(&q);
                acc.gv -= me;
                acc.e += 0.5 * e.dot(&me);
                acc.n += 1;
            }
            acc
        })
        .collect();
    let mut total = Blocks::zero();
    for p in parts {
        total.ww += p.ww;
        total.ms += p.ms;
        total.m += p.m;
        total.gw += p.gw;
        total.gv += p.gv;
        total.e += p.e;
        total.n += p.n;
    }
    let mut h = Matrix6::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&total.ww);
    h.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-total.ms.transpose()));
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-total.ms));
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&total.m);
    let mut g = Vector6::zeros();
    g.fixed_rows_mut::<3>(0).copy_from(&total.gw);
    g.fixed_rows_mut::<3>(3).copy_from(&total.gv);
    Lin {
        h,
        g,
        e: total.e,
        n: total.n,
    }
}

/// Cost at `t` with the correspondences and Mahalanobis matrices of the last linearisation
/// (small_gicp's `compute_error`).
fn error(source: &CovCloud, target: &CovCloud, t: &Isometry3<f64>, corr: &[Corr]) -> f64 {
    let (r, tr) = rt(t);
    let parts: Vec<f64> = source
        .points
        .par_chunks(CHUNK)
        .zip(corr.par_chunks(CHUNK))
        .map(|(pts, cs)| {
            let mut s = 0.0;
            for (a, c) in pts.iter().zip(cs) {
                let Some(b) = target.points.get(c.target as usize) else {
                    continue;
                };
                let e = v64(b) - (r * v64(a) + tr);
                s += 0.5 * e.dot(&(c.m * e));
            }
            s
        })
        .collect();
    parts.iter().sum()
}

/// Left update `[exp(ω) | v] · T`.
pub fn left_update(delta: &Vector6<f64>, t: &Isometry3<f64>) -> Isometry3<f64> {
    let w = Vector3::new(delta[0], delta[1], delta[2]);
    let v = Vector3::new(delta[3], delta[4], delta[5]);
    let rd = UnitQuaternion::from_scaled_axis(w);
    let rot = rd * t.rotation;
    let trans = rd * t.translation.vector + v;
    Isometry3::from_parts(Translation3::from(trans), rot)
}

fn solve(h: &Matrix6<f64>, g: &Vector6<f64>) -> Option<Vector6<f64>> {
    if let Some(ch) = h.cholesky() {
        return Some(ch.solve(&(-g)));
    }
    h.lu().solve(&(-g))
}

/// Aligns `source` to `target` starting from `target_from_source_guess`.
pub fn align(
    source: &CovCloud,
    target: &CovCloud,
    target_from_source_guess: &Isometry3<f64>,
    params: &GicpParams,
) -> GicpResult {
    let mut t = *target_from_source_guess;
    let max_d2 = params.max_correspondence_distance.powi(2);
    let mut corr = vec![Corr::EMPTY; source.len()];
    let mut lambda = params.init_lambda;
    let mut converged = false;
    let mut iterations = 0;
    let mut last = Lin {
        h: Matrix6::zeros(),
        g: Vector6::zeros(),
        e: 0.0,
        n: 0,
    };
    // Cost at `t` with the last correspondences, kept so no extra pass is needed at the end.
    let mut cost = 0.0;
    if source.is_empty() || target.is_empty() {
        return GicpResult {
            target_from_source: t,
            converged: false,
            iterations: 0,
            num_inliers: 0,
            error: 0.0,
            hessian: Matrix6::zeros(),
        };
    }
    for it in 0..params.max_iterations {
        iterations = it + 1;
        let lin = linearize(source, target, &t, max_d2, &mut corr);
        cost = lin.e;
        let mut success = false;
        for _ in 0..params.max_inner_iterations.max(1) {
            let damped = lin.h + Matrix6::identity() * lambda;
            let Some(delta) = solve(&damped, &lin.g) else {
                lambda *= params.lambda_factor;
                continue;
            };
            let t_new = left_update(&delta, &t);
            let e_new = error(source, target, &t_new, &corr);
            if e_new <= lin.e {
                converged = delta.fixed_rows::<3>(0).norm() <= params.rotation_eps
                    && delta.fixed_rows::<3>(3).norm() <= params.translation_eps;
                t = t_new;
                cost = e_new;
                lambda /= params.lambda_factor;
                success = true;
                break;
            }
            lambda *= params.lambda_factor;
        }
        last = lin;
        if !success || converged {
            // No step lowers the cost: at a minimum of this correspondence set.
            converged |= !success;
            break;
        }
    }
    GicpResult {
        target_from_source: t,
        converged,
        iterations,
        num_inliers: last.n,
        error: cost,
        hessian: last.h,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reused_correspondences_equal_a_fresh_search() {
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        // A floor and two walls sampled every ~0.25 m, like a voxelised scan.
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..30 {
                let (u, v) = (i as f32 * 0.25, j as f32 * 0.25);
                pts.push([u, v, 0.02 * rnd()]);
                pts.push([u, 0.02 * rnd(), v * 0.4]);
                pts.push([0.02 * rnd(), u * 0.7, v * 0.4]);
            }
        }
        let target = CovCloud::new(pts, 10).expect("cloud");
        assert!(target.grid.is_some());
        let max_d2 = 0.5f64 * 0.5;
        let max_d2_f32 = (max_d2 * (1.0 + 1e-5)) as f32;
        let max_d_f32 = max_d2_f32.sqrt();
        let (mut reused, mut asked) = (0, 0);
        for _ in 0..2000 {
            let mut q = [rnd() * 11.0 - 0.5, rnd() * 8.0 - 0.5, rnd() * 4.0 - 0.5];
            let mut c = Corr::EMPTY;
            // A GICP-like sequence of shrinking moves, the last one none at all.
            for step in [0.0f32, 0.05, 0.005, 5e-4, 0.0] {
                for v in &mut q {
                    *v += step * (rnd() - 0.5);
                }
                let got = nearest_reusing(&target, &q, max_d2_f32, max_d_f32, &mut c);
                assert_eq!(got, target.nearest_within(&q, max_d2_f32), "query {q:?}");
                if step > 0.0 && step < 0.01 {
                    asked += 1;
                    // A search records its query; a reused answer keeps the old one.
                    reused += (c.query != q) as usize;
                }
            }
        }
        // Most moves of ≤ 5 mm are decided without a search (queries here are anywhere in the
        // room, not only near surfaces as in GICP).
        assert!(reused * 10 > asked * 6, "{reused} of {asked} reused");
    }
}
