//! Evaluation: Fréchet distance, pytorch-fid's Inception-v3 in Burn, paired map metrics.
//!
//! * [`frechet`]: feature statistics and the Fréchet distance (symmetric eigendecompositions
//!   in f64, validated against pytorch-fid's `scipy.linalg.sqrtm` route).
//! * [`inception`]: pytorch-fid's FID Inception-v3 (2048-d pool3 features) in Burn.
//! * [`weights`]: its parameters from pytorch-fid's `.pth` checkpoint, or from a seeded hash
//!   (`fd_random_inception` when no checkpoint is given; never called FID).
//! * [`dataset`], [`report`]: the paired test set and `ganslam eval` (pixel metrics against
//!   `pairedB/` with `ogm::metrics`, report and PNG grids).
//! * [`real`]: `ganslam eval-real`, a real map scored against a registered plan.
//! * [`sets`]: the scorecard's benchmark sets (one per SLAM error) and their table.
pub mod dataset;
pub mod frechet;
pub mod inception;
pub mod real;
pub mod report;
pub mod sets;
pub mod weights;

use std::path::Path;

pub use frechet::{FeatureStats, frechet_distance};
pub use inception::{FEATURE_DIM, FidInception, GrayImage, INPUT_SIZE};
pub use report::{EvalOptions, EvalReport, Subject, run_eval};
pub use weights::{HashWeights, PthWeights, WeightSource};

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("features: {0}")]
    Features(String),
    #[error("Inception weights: {0}")]
    Weights(String),
    #[error("dataset: {0}")]
    Dataset(String),
    #[error("{path}: {msg}")]
    File { path: String, msg: String },
}

impl EvalError {
    pub(crate) fn file(path: &Path, msg: impl std::fmt::Display) -> Self {
        EvalError::File {
            path: path.display().to_string(),
            msg: msg.to_string(),
        }
    }
}
