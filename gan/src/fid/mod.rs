//! Evaluation: Fréchet distance, pytorch-fid's Inception-v3 in Burn, paired map metrics.
//!
//! * [`frechet`]: feature statistics and the Fréchet distance (symmetric eigendecompositions
//!   in f64, validated against pytorch-fid's `scipy.linalg.sqrtm` route).
pub mod frechet;

pub use frechet::{FeatureStats, frechet_distance};

#[derive(Debug, thiserror::Error)]
pub enum FidError {
    #[error("features: {0}")]
    Features(String),
    #[error("{path}: {msg}")]
    File { path: String, msg: String },
}
