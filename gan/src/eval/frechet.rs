//! Fréchet distance between two Gaussians fitted to feature sets (the FID formula).
//!
//! d² = ‖μ₁−μ₂‖² + Tr Σ₁ + Tr Σ₂ − 2·Tr (Σ₁Σ₂)^{1/2}. pytorch-fid takes `scipy.linalg.sqrtm`
//! of the non-symmetric product; here the trace comes from two symmetric eigendecompositions
//! instead: Tr (Σ₁Σ₂)^{1/2} = Σᵢ √λᵢ(Σ₁^{1/2} Σ₂ Σ₁^{1/2}), since Σ₁Σ₂ is similar to that
//! symmetric PSD matrix. Everything is f64.
//!
//! With fewer samples than dimensions (FID on 1,000 maps has 2048-d features) the same trace
//! is cheaper in sample space: with centred feature rows A (n₁×d) and B (n₂×d),
//! Σ₁Σ₂ = AᵀA·BᵀB / ((n₁−1)(n₂−1)) has the non-zero eigenvalues of C Cᵀ with C = A Bᵀ, so
//! Tr (Σ₁Σ₂)^{1/2} = Σᵢ √λᵢ(C Cᵀ) / √((n₁−1)(n₂−1)) — one symmetric eigendecomposition of an
//! n×n matrix instead of two of d×d. Both routes are tested to agree.
use nalgebra::{DMatrix, DVector, SymmetricEigen};

use super::EvalError;

/// Mean and (unbiased, N−1) covariance of a feature set, as `numpy.cov(rowvar=False)`.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureStats {
    pub mean: DVector<f64>,
    pub cov: DMatrix<f64>,
    /// How many feature vectors the statistics came from.
    pub n: usize,
    /// The centred feature rows (n × d), kept for the sample-space route; `None` when the
    /// statistics were given directly.
    pub centered: Option<DMatrix<f64>>,
}

impl FeatureStats {
    /// Statistics of `rows` feature vectors of equal length (at least two rows).
    pub fn from_rows<R: AsRef<[f32]>>(rows: &[R]) -> Result<Self, EvalError> {
        let n = rows.len();
        if n < 2 {
            return Err(EvalError::Features(format!(
                "need at least 2 feature vectors for a covariance, got {n}"
            )));
        }
        let d = rows[0].as_ref().len();
        if d == 0 {
            return Err(EvalError::Features("feature vectors are empty".into()));
        }
        let mut x = DMatrix::<f64>::zeros(n, d);
        for (i, r) in rows.iter().enumerate() {
            let r = r.as_ref();
            if r.len() != d {
                return Err(EvalError::Features(format!(
                    "feature vector {i} has {} values, expected {d} like vector 0",
                    r.len()
                )));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(EvalError::Features(format!(
                    "feature vector {i} value {j} is not finite ({})",
                    r[j]
                )));
            }
            for (j, v) in r.iter().enumerate() {
                x[(i, j)] = *v as f64;
            }
        }
        Ok(Self::from_matrix(x))
    }

    /// Statistics of the rows of `x` (n × d, n ≥ 2 assumed by the caller).
    fn from_matrix(mut x: DMatrix<f64>) -> Self {
        let n = x.nrows();
        let mean: DVector<f64> = x.row_mean().transpose();
        for mut row in x.row_iter_mut() {
            row -= mean.transpose();
        }
        let cov = (x.transpose() * &x) / (n as f64 - 1.0);
        FeatureStats {
            mean,
            cov,
            n,
            centered: Some(x),
        }
    }

    /// Statistics given directly (no sample-space route).
    pub fn from_moments(mean: DVector<f64>, cov: DMatrix<f64>, n: usize) -> Self {
        FeatureStats {
            mean,
            cov,
            n,
            centered: None,
        }
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }
}

/// Σ^{1/2} of a symmetric PSD matrix; eigenvalues below 0 (rounding) are clamped to 0.
pub fn sqrt_psd(m: &DMatrix<f64>) -> DMatrix<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = SymmetricEigen::new(sym);
    let s = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    let v = &eig.eigenvectors;
    // V diag(s) Vᵀ
    let mut vs = v.clone();
    for (j, mut col) in vs.column_iter_mut().enumerate() {
        col *= s[j];
    }
    vs * v.transpose()
}

/// Tr (Σ₁Σ₂)^{1/2} through Σ₁^{1/2} Σ₂ Σ₁^{1/2}.
pub fn trace_sqrt_product(s1: &DMatrix<f64>, s2: &DMatrix<f64>) -> f64 {
    let r = sqrt_psd(s1);
    let m = &r * s2 * &r;
    let m = (&m + m.transpose()) * 0.5;
    m.symmetric_eigenvalues()
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .sum()
}

/// Tr (Σ₁Σ₂)^{1/2} from centred feature rows `a` (n₁×d) and `b` (n₂×d), in sample space.
pub fn trace_sqrt_product_low_rank(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let (n1, n2) = (a.nrows(), b.nrows());
    let c = a * b.transpose();
    let g = if n1 <= n2 {
        &c * c.transpose()
    } else {
        c.transpose() * &c
    };
    let g = (&g + g.transpose()) * 0.5;
    let s: f64 = g
        .symmetric_eigenvalues()
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .sum();
    s / (((n1 - 1) * (n2 - 1)) as f64).sqrt()
}

/// The Fréchet distance d² between the Gaussians (μ₁, Σ₁) and (μ₂, Σ₂).
pub fn frechet_distance(a: &FeatureStats, b: &FeatureStats) -> Result<f64, EvalError> {
    let d = a.dim();
    if b.dim() != d || a.cov.shape() != (d, d) || b.cov.shape() != (d, d) {
        return Err(EvalError::Features(format!(
            "feature statistics disagree in dimension: {} (cov {:?}) vs {} (cov {:?})",
            d,
            a.cov.shape(),
            b.dim(),
            b.cov.shape()
        )));
    }
    let diff = &a.mean - &b.mean;
    let tr = match (&a.centered, &b.centered) {
        (Some(x), Some(y)) if x.nrows().min(y.nrows()) < d && x.ncols() == d && y.ncols() == d => {
            trace_sqrt_product_low_rank(x, y)
        }
        _ => trace_sqrt_product(&a.cov, &b.cov),
    };
    let dist = diff.dot(&diff) + a.cov.trace() + b.cov.trace() - 2.0 * tr;
    if !dist.is_finite() {
        return Err(EvalError::Features(format!(
            "Fréchet distance is not finite ({dist}); are the features finite?"
        )));
    }
    // Rounding can leave a tiny negative value for identical sets.
    Ok(dist.max(0.0))
}
