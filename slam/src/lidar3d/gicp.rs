//! Generalized ICP on SE(3): Levenberg–Marquardt with a left-multiplicative update (NanoGICP /
//! fast_gicp form), small_gicp's LM schedule and convergence test.
//!
//! Cost: Σ ½ eᵢᵀ Mᵢ eᵢ with eᵢ = bⱼ − T aᵢ, Mᵢ = (C_b + R C_a Rᵀ)⁻¹, bⱼ the nearest target point
//! of T aᵢ within `max_correspondence_distance`. Update `T ← [exp(ω) | v] · T`, for which the
//! residual Jacobian is `[skew(T a) | −I]`.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::cov::{CovCloud, plane_mahalanobis};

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

#[derive(Clone, Copy)]
struct Corr {
    target: u32,
    m: Matrix3<f64>,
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
    // The f32 search radius is widened a hair; the exact f64 test below decides.
    let max_d2_f32 = (max_d2 * (1.0 + 1e-5)) as f32;
    let parts: Vec<Blocks> = source
        .points
        .par_chunks(CHUNK)
        .zip(source.normals.par_chunks(CHUNK))
        .zip(corr.par_chunks_mut(CHUNK))
        .map(|((pts, normals), cs)| {
            let mut acc = Blocks::zero();
            for ((a, na), c) in pts.iter().zip(normals).zip(cs.iter_mut()) {
                c.target = NO_MATCH;
                let q = r * v64(a) + tr;
                let qf = [q.x as f32, q.y as f32, q.z as f32];
                let Some(j) = target.nearest_within(&qf, max_d2_f32) else {
                    continue;
                };
                let (Some(b), Some(nb)) = (target.points.get(j), target.normals.get(j)) else {
                    continue;
                };
                let e = v64(b) - q;
                if e.norm_squared() > max_d2 {
                    continue;
                }
                // (C_b + R C_a Rᵀ)⁻¹ with both covariances planes: R C_a Rᵀ has normal R n_a.
                let m = plane_mahalanobis(nb, &(r * na));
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

/// `t` with its quaternion scaled back onto the unit sphere. nalgebra never renormalises a
/// `UnitQuaternion` product and takes the inverse as the conjugate (|q⁻¹| = |q|, not 1/|q|), so
/// `a⁻¹ · b` doubles the norm error instead of cancelling it; the constant-velocity guess, composed
/// from such products every scan, grew it ×(1 + √2) per scan from rounding until the rotation
/// matrix (scaled by |q|²) shrank the cloud by centimetres. Normalising where poses enter and leave
/// a solve keeps the error at rounding level.
pub fn renormalized(t: &Isometry3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        t.translation,
        UnitQuaternion::new_normalize(t.rotation.into_inner()),
    )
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
    let mut t = renormalized(target_from_source_guess);
    let max_d2 = params.max_correspondence_distance.powi(2);
    let mut corr = vec![
        Corr {
            target: NO_MATCH,
            m: Matrix3::zeros(),
        };
        source.len()
    ];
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
        target_from_source: renormalized(&t),
        converged,
        iterations,
        num_inliers: last.n,
        error: cost,
        hessian: last.h,
    }
}
