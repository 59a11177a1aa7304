//! A cloud with its k-d tree and plane-regularised per-point covariances (GICP's input).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;

use super::Point;
use super::nngrid::{Lookup, NnGrid};

/// Below this many neighbours a covariance is degenerate: identity is used (small_gicp).
const MIN_NEIGHBOURS: usize = 5;
/// The "plane" model's eigenvalue along the normal; 1 in the plane (NanoGICP / small_gicp).
pub const PLANE_EPS: f64 = 1e-3;

#[derive(Debug, thiserror::Error)]
pub enum CovError {
    #[error("cannot build a k-d tree over {n} points: {msg}")]
    Tree { n: usize, msg: String },
}

pub type Tree = ImmutableKdTree<f32, 3>;

/// Points, their k-d tree and covariances, built once and reused (DLO's recycling: a scan's
/// tree and covariances serve as S2S source, S2M source, then next S2S target).
pub struct CovCloud {
    pub points: Vec<Point>,
    pub tree: Tree,
    /// Per point, the unit normal `n` of its plane covariance `C = I − (1 − ε) n nᵀ` (the zero
    /// vector for `C = I`): all a covariance holds ([`CovCloud::cov`]), and what GICP's
    /// closed-form Mahalanobis matrix needs ([`plane_mahalanobis`]).
    pub normals: Vec<Vector3<f64>>,
    /// Voxel hash for GICP's nearest-neighbour queries (the tree answers what it cannot).
    pub grid: Option<NnGrid>,
}

impl std::fmt::Debug for CovCloud {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "CovCloud({} points)", self.points.len())
    }
}

pub fn build_tree(points: &[Point]) -> Result<Tree, CovError> {
    Tree::new_from_slice(points).map_err(|e| CovError::Tree {
        n: points.len(),
        msg: format!("{e:?}"),
    })
}

impl CovCloud {
    /// Builds the tree and computes covariances from the `k` nearest neighbours.
    pub fn new(points: Vec<Point>, k: usize) -> Result<Self, CovError> {
        let tree = build_tree(&points)?;
        let grid = build_grid(&points, &tree);
        let normals = normals_with(&points, &tree, grid.as_ref(), k);
        Ok(CovCloud {
            points,
            tree,
            normals,
            grid,
        })
    }

    /// From points with already known covariance normals (e.g. a submap of cached keyframes).
    pub fn with_normals(points: Vec<Point>, normals: Vec<Vector3<f64>>) -> Result<Self, CovError> {
        let tree = build_tree(&points)?;
        let grid = build_grid(&points, &tree);
        Ok(CovCloud {
            points,
            tree,
            normals,
            grid,
        })
    }

    /// The covariance of point `i` ([`plane_cov`] of its normal).
    pub fn cov(&self, i: usize) -> Option<Matrix3<f64>> {
        self.normals.get(i).map(plane_cov)
    }

    /// Index of the nearest point to `q` if it is within `sqrt(max_d2)` (exact).
    #[inline]
    pub fn nearest_within(&self, q: &Point, max_d2: f32) -> Option<usize> {
        if let Some(g) = &self.grid {
            match g.nearest_within(q, max_d2) {
                Lookup::Found(i, _) => return Some(i as usize),
                Lookup::None => return None,
                Lookup::Unknown => {}
            }
        }
        let nn = self
            .tree
            .query(q)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute();
        (nn.distance <= max_d2).then_some(nn.item as usize)
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Points and covariance normals moved into another frame (`dst_from_src`); a plane
    /// covariance rotates as `R C Rᵀ`, i.e. its normal as `R n`, so nothing is recomputed.
    pub fn transformed(&self, dst_from_src: &Isometry3<f64>) -> (Vec<Point>, Vec<Vector3<f64>>) {
        let r = dst_from_src.rotation.to_rotation_matrix().into_inner();
        let pts = self
            .points
            .iter()
            .map(|p| {
                let q = dst_from_src * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let normals = self.normals.iter().map(|n| r * n).collect();
        (pts, normals)
    }
}

/// A voxel hash whose cell edge is the median distance to the 24th nearest neighbour (of a
/// sample): ~20–30 points per cell whatever the density, also in a submap where several
/// keyframes overlap. Then a 10- or 20-NN ball nearly always fits the 3×3×3 block (the tree is
/// rarely asked) and a correspondence query touches 1–4 cells; smaller cells (8th, 16th
/// neighbour) measured slower on VLP-16 sweeps. `None` for small clouds, where the tree is as
/// fast.
fn build_grid(points: &[Point], tree: &Tree) -> Option<NnGrid> {
    const SAMPLES: usize = 32;
    if points.len() < 4 * SAMPLES {
        return None;
    }
    let step = points.len() / SAMPLES;
    const KTH: usize = 24;
    let kth = NonZeroUsize::new(KTH + 1)?;
    let mut d: Vec<f32> = (0..SAMPLES)
        .filter_map(|i| {
            let nn = tree
                .query(&points[i * step])
                .nearest_n::<SquaredEuclidean<f32>>(kth)
                .execute();
            nn.get(KTH).map(|r| r.distance)
        })
        .collect();
    if d.len() < SAMPLES / 2 {
        return None;
    }
    let mid = d.len() / 2;
    let (_, s2, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
    let edge = (*s2 as f64).sqrt();
    NnGrid::new(points, edge.max(1e-3))
}

/// Per-point covariances: sample covariance of the `k` nearest neighbours (the point included),
/// its eigenvalues replaced by (1e-3, 1, 1) ascending: a unit disc with the normal along the
/// smallest eigenvector. Parallel over points.
pub fn covariances(points: &[Point], tree: &Tree, k: usize) -> Vec<Matrix3<f64>> {
    covariances_with(points, tree, None, k)
}

/// As [`covariances`], with the neighbours taken from the voxel hash `grid` (built over
/// `points`, as [`CovCloud::new`] does) where it can prove them exact (most points: cells hold
/// ~20–30 points, k is 10–20), cell by cell ([`NnGrid::self_knn`]), and from the tree otherwise.
/// The neighbour lists, hence the covariances, are the same either way.
pub fn covariances_with(
    points: &[Point],
    tree: &Tree,
    grid: Option<&NnGrid>,
    k: usize,
) -> Vec<Matrix3<f64>> {
    normals_with(points, tree, grid, k)
        .iter()
        .map(plane_cov)
        .collect()
}

/// The plane normal behind each of [`covariances_with`]'s covariances (zero where it is the
/// identity): `covariances_with = normals_with` mapped through [`plane_cov`].
pub fn normals_with(
    points: &[Point],
    tree: &Tree,
    grid: Option<&NnGrid>,
    k: usize,
) -> Vec<Vector3<f64>> {
    let k = k.max(1);
    let kk = NonZeroUsize::new(k).unwrap_or(NonZeroUsize::MIN);
    let from_tree = |p: &Point| {
        let nn = tree
            .query(p)
            .nearest_n::<SquaredEuclidean<f32>>(kk)
            .execute();
        normal_of(points, nn.iter().map(|r| r.item as usize))
    };
    match grid {
        Some(g) => g.self_knn(k, |i, nn| match nn {
            Some(nn) => normal_of(points, nn.iter().map(|&j| j as usize)),
            None => from_tree(&points[i]),
        }),
        None => points.par_iter().with_min_len(256).map(from_tree).collect(),
    }
}

/// `I − (1 − ε) n nᵀ`: the plane covariance of normal `n` (the identity for `n = 0`).
pub fn plane_cov(n: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() - (1.0 - PLANE_EPS) * n * n.transpose()
}

/// The normal of the plane-regularised sample covariance of the given neighbours (zero, i.e.
/// an identity covariance, below `MIN_NEIGHBOURS`).
fn normal_of(points: &[Point], nn: impl ExactSizeIterator<Item = usize>) -> Vector3<f64> {
    let n = nn.len();
    if n < MIN_NEIGHBOURS {
        return Vector3::zeros();
    }
    let mut sum = Vector3::zeros();
    let mut sum2 = Matrix3::zeros();
    for j in nn {
        let q = points[j];
        let v = Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64);
        sum += v;
        sum2 += v * v.transpose();
    }
    let n = n as f64;
    let mean = sum / n;
    let c = sum2 / n - mean * mean.transpose();
    smallest_eigenvector(&c)
}

/// `(C_b + C_a)⁻¹` for plane covariances `C = I − α n nᵀ` (α = 1 − ε) with normals `u`, `v`
/// (unit, or zero for an identity covariance): `C_b + C_a = 2I − α U Uᵀ` with `U = [u v]`, so by
/// Woodbury the inverse is `½ I + (α/4) U K Uᵀ`, `K = (I₂ − (α/2) UᵀU)⁻¹`, a 2×2 inverse instead
/// of a general 3×3 one. `UᵀU`'s eigenvalues are ≤ 2, so `det K⁻¹ ≥ ε·(1 − α/2) > 0`.
#[inline]
pub fn plane_mahalanobis(u: &Vector3<f64>, v: &Vector3<f64>) -> Matrix3<f64> {
    let h = 0.5 * (1.0 - PLANE_EPS);
    let (p, q, s) = (1.0 - h * u.dot(u), -h * u.dot(v), 1.0 - h * v.dot(v));
    let c = 0.5 * h / (p * s - q * q);
    let (c11, c12, c22) = (c * s, -c * q, c * p);
    let mut m = Matrix3::identity() * 0.5;
    for i in 0..3 {
        for j in i..3 {
            let x = c11 * u[i] * u[j] + c12 * (u[i] * v[j] + v[i] * u[j]) + c22 * v[i] * v[j];
            m[(i, j)] += x;
            if i != j {
                m[(j, i)] += x;
            }
        }
    }
    m
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite 3×3 matrix
/// (a sample covariance): the eigenvalue by Newton's method on the characteristic cubic (or its
/// trigonometric solution where Newton is slow), the eigenvector from the largest cross product
/// of rows of `C − λI`; falls back to the iterative solver when that is ill-conditioned
/// (repeated smallest eigenvalue, e.g. collinear neighbours).
pub fn smallest_eigenvector(c: &Matrix3<f64>) -> Vector3<f64> {
    let scale = c.abs().max();
    if scale > 0.0 && scale.is_finite() {
        let a = c / scale;
        if let Some(lambda) = smallest_root_newton(&a)
            && let Some(n) = null_vector(&(a - Matrix3::identity() * lambda))
        {
            return n;
        }
        let q = a.trace() / 3.0;
        let p1 = a.m12 * a.m12 + a.m13 * a.m13 + a.m23 * a.m23;
        let p2 = (a.m11 - q).powi(2) + (a.m22 - q).powi(2) + (a.m33 - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        if p > 1e-12 {
            let b = (a - Matrix3::identity() * q) / p;
            let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
            let phi = r.acos() / 3.0;
            // Eigenvalues q + 2p cos(phi + 2πk/3); the smallest is k = 1.
            let lambda = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
            if let Some(n) = null_vector(&(a - Matrix3::identity() * lambda)) {
                return n;
            }
        }
    }
    let eig = c.symmetric_eigen();
    let mut k = 0;
    for i in 1..3 {
        if eig.eigenvalues[i] < eig.eigenvalues[k] {
            k = i;
        }
    }
    eig.eigenvectors.column(k).into_owned()
}

/// The smallest root of `det(A − λI)` for a symmetric PSD `A` scaled to entries ≤ 1, by Newton's
/// method from 0: left of its smallest root the cubic `λ³ − tλ² + mλ − d` is increasing and
/// concave, so the iterates climb monotonically and, for a plane-like neighbourhood (smallest
/// eigenvalue well below the others), converge in 3–5 steps, several times cheaper than the
/// `acos`/`cos` of the closed form. `None` when it is slow (nearly repeated smallest root).
fn smallest_root_newton(a: &Matrix3<f64>) -> Option<f64> {
    let t = a.trace();
    let m = a.m11 * a.m22 - a.m12 * a.m12 + a.m11 * a.m33 - a.m13 * a.m13 + a.m22 * a.m33
        - a.m23 * a.m23;
    let d = a.determinant();
    let mut l = 0.0f64;
    for _ in 0..12 {
        let f = ((l - t) * l + m) * l - d;
        let fp = (3.0 * l - 2.0 * t) * l + m;
        if fp <= 0.0 {
            return None;
        }
        let step = f / fp;
        l -= step;
        if step.abs() <= 1e-14 {
            return Some(l);
        }
    }
    None
}

/// Unit vector spanning the null space of a rank-2 symmetric `m` (the largest cross product of
/// its rows); `None` when no cross product is clearly non-zero (rank < 2: repeated eigenvalue).
fn null_vector(m: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let cands = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let mut best = cands[0];
    for v in &cands[1..] {
        if v.norm_squared() > best.norm_squared() {
            best = *v;
        }
    }
    // Well separated from the middle eigenvalue: the cross product is reliable.
    (best.norm_squared() > 1e-10).then(|| best.normalize())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeded uniform numbers in [-0.5, 0.5) (a 64-bit LCG's high bits).
    fn centred(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn plane_covariance_has_normal_eigenvalue_eps() {
        // Points on the plane z = 0.5 x (normal ∝ (-0.5, 0, 1)).
        let mut pts = Vec::new();
        for i in 0..10 {
            for j in 0..10 {
                let x = i as f32 * 0.1;
                let y = j as f32 * 0.1;
                pts.push([x, y, 0.5 * x]);
            }
        }
        let c = CovCloud::new(pts, 20).unwrap();
        let n = Vector3::new(-0.5, 0.0, 1.0).normalize();
        let cov = c.cov(55).unwrap();
        assert!(((n.transpose() * cov * n)[0] - PLANE_EPS).abs() < 1e-6);
        let t = Vector3::new(1.0, 0.0, 0.5).normalize();
        assert!(((t.transpose() * cov * t)[0] - 1.0).abs() < 1e-6);
        assert!((cov.determinant() - PLANE_EPS).abs() < 1e-9);
    }

    #[test]
    fn plane_mahalanobis_is_the_inverse() {
        let mut rnd = centred(99);
        for i in 0..300 {
            let u = Vector3::new(rnd(), rnd(), rnd()).normalize();
            let w = Vector3::new(rnd(), rnd(), rnd()).normalize();
            // Generic, nearly parallel (converged GICP: same surface), identity covariances.
            let v = match i % 4 {
                0 => w,
                1 => (u + 1e-4 * w).normalize(),
                2 => -u,
                _ => Vector3::zeros(),
            };
            let want = (plane_cov(&u) + plane_cov(&v)).try_inverse().unwrap();
            let got = plane_mahalanobis(&u, &v);
            let rel = (got - want).abs().max() / want.abs().max();
            assert!(rel < 1e-9, "case {i}: relative error {rel}");
            // A normal's sign does not matter.
            let flipped = plane_mahalanobis(&-u, &v);
            assert!(
                (flipped - got).abs().max() / want.abs().max() < 1e-12,
                "case {i}"
            );
        }
    }

    #[test]
    fn closed_form_eigenvector_matches_iterative_solver() {
        let mut rnd = centred(12345);
        for i in 0..500 {
            let a = Matrix3::from_fn(|_, _| rnd());
            // Mix of generic, flat (plane-like) and nearly isotropic matrices.
            let d = match i % 3 {
                0 => Matrix3::from_diagonal(&Vector3::new(1.0, 0.5, 0.1)),
                1 => Matrix3::from_diagonal(&Vector3::new(1.0, 0.8, 1e-6)),
                _ => Matrix3::from_diagonal(&Vector3::new(1.0, 1.0 - 1e-3, 0.99)),
            };
            let q = a.qr().q();
            let c = q * d * q.transpose();
            let n = smallest_eigenvector(&c);
            let eig = c.symmetric_eigen();
            let k = (0..3)
                .min_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]))
                .unwrap();
            let m = eig.eigenvectors.column(k);
            assert!((n.dot(&m).abs() - 1.0).abs() < 1e-6, "case {i}: {n} vs {m}");
            // Separated smallest eigenvalues (generic and flat) take the Newton path.
            if i % 3 != 2 {
                let scale = c.abs().max();
                let l = smallest_root_newton(&(c / scale)).expect("Newton converges");
                assert!(
                    (l * scale - eig.eigenvalues[k]).abs() < 1e-12,
                    "case {i}: {l}"
                );
            }
        }
        // Collinear neighbours: repeated zero eigenvalue, any unit normal ⟂ the line is valid.
        let line = Vector3::new(1.0, 2.0, 2.0) / 3.0;
        let n = smallest_eigenvector(&(line * line.transpose()));
        assert!(n.dot(&line).abs() < 1e-9 && (n.norm() - 1.0).abs() < 1e-12);
    }
}
