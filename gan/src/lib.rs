//! CUT/QS-Attn GAN in Burn: networks, losses, training, checkpoints and map cleaning.
//!
//! * [`nets`]: CUT's ResNet generator (with NCE taps at CUT's layer indices) and the antialiased
//!   PatchGAN discriminator.
//! * [`nce`]: PatchSampleF, PatchNCE, QS-Attn global query selection.
//! * [`train`]: the CUT training loop (LSGAN + PatchNCE on X + identity NCE on Y), checkpoints,
//!   exact resume.
//! * [`clean`]: the paper's inference pipeline ([`Cleaner`]).
//! * [`bootstrap`]: clean-plan / synthetically-damaged pairs for training before `generate`.
//! * [`config`]: model and training presets (`configs/gan/*.json`) and their validation.
//! * [`data`]: the `generate` dataset folders, tensor encoding, paired and registered targets.
//! * [`curve`]: a run's loss curves as a PNG.
//! * [`eval`]: `ganslam eval`: the Fréchet distance with pytorch-fid's Inception (`frechet`,
//!   `inception`, `weights`), pixel metrics and the floor-plan scorecard (`report`), its sets,
//!   real maps against plans (`real`).
//! * CPU kernels, each beside the op it serves: [`fused`] (instance norm + ReLU, blur-pool),
//!   [`fused_conv`] (training convs), [`winograd`] and [`direct_conv`] (inference convs).
pub mod bootstrap;
pub mod clean;
pub mod config;
pub mod curve;
pub mod data;
pub mod eval;
pub mod kernels;
pub mod nce;
pub mod nets;
pub mod train;

pub use burn::tensor::Device;
pub use clean::{CleanOptions, Cleaner};
pub use config::{GanConfig, InitType, ModelConfig, PairedMode, QsMode};
pub use nce::PatchSampleF;
pub use nets::{Discriminator, Generator};
pub use train::{StepLosses, Trainer};

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum GanError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: bad config: {msg}")]
    Config { path: String, msg: String },
    #[error("{path}: cannot read image: {msg}")]
    Image { path: String, msg: String },
    #[error("dataset: {0}")]
    Dataset(String),
    #[error("{path}: cannot read/write weights: {msg}")]
    Weights { path: String, msg: String },
    #[error("shape mismatch: {0}")]
    Shape(String),
    /// A weight file's checksum trailer (`ogm::io::seal`) refused it.
    #[error(transparent)]
    Seal(#[from] ogm::io::SealError),
}

impl GanError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        GanError::Io {
            path: path.display().to_string(),
            source,
        }
    }
    pub(crate) fn weights(path: &Path, e: impl std::fmt::Display) -> Self {
        GanError::Weights {
            path: path.display().to_string(),
            msg: e.to_string(),
        }
    }
}

/// [`ogm::io::write_atomic`] with the error naming `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), GanError> {
    ogm::io::write_atomic(path, bytes).map_err(|e| GanError::io(path, e))
}

/// The default compute device: Flex CPU, or a GPU backend when compiled in (`wgpu`/`cuda`
/// features; `BURN_DEVICE` overrides).
pub fn default_device() -> Device {
    Device::default()
}
