//! A cloud with its k-d tree and plane-regularised per-point covariances (GICP's input).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Isometry3, Matrix3, Vector3};
use rayon::prelude::*;

use super::Point;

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
    pub covs: Vec<Matrix3<f64>>,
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
        let covs = covariances(&points, &tree, k);
        Ok(CovCloud { points, tree, covs })
    }

    /// From points with already known covariances (e.g. a submap of cached keyframes).
    pub fn with_covs(points: Vec<Point>, covs: Vec<Matrix3<f64>>) -> Result<Self, CovError> {
        let tree = build_tree(&points)?;
        Ok(CovCloud { points, tree, covs })
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Points and covariances moved into another frame (`dst_from_src`); covariances rotate as
    /// `R C Rᵀ`, so nothing has to be recomputed.
    pub fn transformed(&self, dst_from_src: &Isometry3<f64>) -> (Vec<Point>, Vec<Matrix3<f64>>) {
        let r = dst_from_src.rotation.to_rotation_matrix().into_inner();
        let pts = self
            .points
            .iter()
            .map(|p| {
                let q = dst_from_src * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                [q.x as f32, q.y as f32, q.z as f32]
            })
            .collect();
        let covs = self.covs.iter().map(|c| r * c * r.transpose()).collect();
        (pts, covs)
    }
}

/// Per-point covariances: sample covariance of the `k` nearest neighbours (the point included),
/// its eigenvalues replaced by (1e-3, 1, 1) ascending: a unit disc with the normal along the
/// smallest eigenvector. Parallel over points.
pub fn covariances(points: &[Point], tree: &Tree, k: usize) -> Vec<Matrix3<f64>> {
    let k = NonZeroUsize::new(k.max(1)).unwrap_or(NonZeroUsize::MIN);
    points
        .par_iter()
        .with_min_len(256)
        .map(|p| {
            let nn = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f32>>(k)
                .execute();
            if nn.len() < MIN_NEIGHBOURS {
                return Matrix3::identity();
            }
            let mut sum = Vector3::zeros();
            let mut sum2 = Matrix3::zeros();
            for r in &nn {
                let q = points[r.item as usize];
                let v = Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64);
                sum += v;
                sum2 += v * v.transpose();
            }
            let n = nn.len() as f64;
            let mean = sum / n;
            let c = sum2 / n - mean * mean.transpose();
            plane_regularise(&c)
        })
        .collect()
}

/// `V diag(eps, 1, 1) Vᵀ` with V the eigenvectors of `c` (ascending eigenvalues).
pub fn plane_regularise(c: &Matrix3<f64>) -> Matrix3<f64> {
    let eig = c.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let n = eig.eigenvectors.column(order[0]).into_owned();
    // V diag(eps,1,1) Vᵀ = I - (1-eps) n nᵀ.
    Matrix3::identity() - (1.0 - PLANE_EPS) * n * n.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let cov = c.covs[55];
        assert!(((n.transpose() * cov * n)[0] - PLANE_EPS).abs() < 1e-6);
        let t = Vector3::new(1.0, 0.0, 0.5).normalize();
        assert!(((t.transpose() * cov * t)[0] - 1.0).abs() < 1e-6);
        assert!((cov.determinant() - PLANE_EPS).abs() < 1e-9);
    }
}
