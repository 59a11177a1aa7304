//! Where the Inception parameters come from: pytorch-fid's checkpoint, or a hash.
//!
//! [`PthWeights`] reads a PyTorch state dict (`pt_inception-2015-12-05-6726825d.pth`, zip or
//! legacy serialisation) with `pytorch-reader`, by pytorch-fid's own key names.
//! [`HashWeights`] makes every parameter a pure function of (seed, key, element index): a
//! splitmix64 hash with exact integer arithmetic and one f64 → f32 rounding, which
//! `scripts/inception_fixture.py` computes identically with numpy. The port is verified on those
//! weights without shipping 95 MB, and the same weights (seed 0) give `fd_random_inception`
//! when no checkpoint is supplied.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use pytorch_reader::{DType, PytorchReader};

use super::EvalError;

/// A named parameter store for the Inception network.
pub trait WeightSource {
    /// The tensor `name` as f32 values (row-major) with exactly `shape`.
    fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, EvalError>;
    /// Human-readable origin, for reports.
    fn describe(&self) -> String;
}

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// FNV-1a, 64-bit, of the UTF-8 bytes.
pub fn fnv1a64(s: &str) -> u64 {
    s.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// u in [0, 1) for element `i` of the tensor `name`.
pub fn hash_uniform(seed: u64, name: &str, i: u64) -> f64 {
    let mut z = (fnv1a64(name) ^ seed)
        .wrapping_add(i.wrapping_mul(GOLDEN))
        .wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Deterministic pseudo-random Inception parameters (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HashWeights {
    pub seed: u64,
}

impl HashWeights {
    pub fn new(seed: u64) -> Self {
        HashWeights { seed }
    }

    /// The value of every element, as the fixture script defines it.
    pub fn values(&self, name: &str, shape: &[usize]) -> Vec<f32> {
        let n: usize = shape.iter().product();
        let u = |i: usize| hash_uniform(self.seed, name, i as u64);
        let f: Box<dyn Fn(f64) -> f64> = if name.ends_with("conv.weight") {
            let fan_in: usize = shape.iter().skip(1).product();
            let bound = (6.0 / fan_in.max(1) as f64).sqrt();
            Box::new(move |u| (2.0 * u - 1.0) * bound)
        } else if name.ends_with("bn.weight") {
            Box::new(|u| 0.8 + 0.4 * u)
        } else if name.ends_with("bn.bias") || name.ends_with("bn.running_mean") {
            Box::new(|u| 0.2 * (2.0 * u - 1.0))
        } else if name.ends_with("bn.running_var") {
            Box::new(|u| 0.5 + u)
        } else {
            Box::new(|u| 0.01 * (2.0 * u - 1.0))
        };
        (0..n).map(|i| f(u(i)) as f32).collect()
    }
}

impl WeightSource for HashWeights {
    fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, EvalError> {
        Ok(self.values(name, shape))
    }
    fn describe(&self) -> String {
        format!("random Inception (hash weights, seed {})", self.seed)
    }
}

/// A PyTorch state dict on disk, read lazily tensor by tensor.
pub struct PthWeights {
    path: PathBuf,
    tensors: HashMap<String, pytorch_reader::Tensor>,
}

impl PthWeights {
    /// Open `path`. Keys may carry a `module.` prefix (DataParallel saves); it is stripped.
    pub fn open(path: &Path) -> Result<Self, EvalError> {
        let reader = PytorchReader::new(path).map_err(|e| EvalError::file(path, e))?;
        let tensors: HashMap<String, pytorch_reader::Tensor> = reader
            .into_tensors()
            .into_iter()
            .map(|(k, t)| (k.strip_prefix("module.").unwrap_or(&k).to_string(), t))
            .collect();
        if tensors.is_empty() {
            return Err(EvalError::file(path, "no tensors in this checkpoint"));
        }
        // torchvision's ImageNet Inception has the same layer names but 1000 classes and
        // different blocks; FID needs the TF 2015-12-05 port with 1008.
        if let Some(fc) = tensors.get("fc.weight")
            && fc.shape() != [1008, 2048]
        {
            return Err(EvalError::file(
                path,
                format!(
                    "fc.weight has shape {:?}, expected [1008, 2048]: this is not pytorch-fid's \
                     pt_inception-2015-12-05 checkpoint (torchvision's Inception is not the FID network)",
                    fc.shape()
                ),
            ));
        }
        Ok(PthWeights {
            path: path.to_path_buf(),
            tensors,
        })
    }

    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(|k| k.as_str())
    }
}

impl WeightSource for PthWeights {
    fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, EvalError> {
        let t = self.tensors.get(name).ok_or_else(|| {
            EvalError::file(
                &self.path,
                format!("key `{name}` missing (expected shape {shape:?}); is this pytorch-fid's Inception checkpoint?"),
            )
        })?;
        if t.shape() != shape {
            return Err(EvalError::file(
                &self.path,
                format!("key `{name}` has shape {:?}, expected {shape:?}", t.shape()),
            ));
        }
        let bytes = t
            .read()
            .map_err(|e| EvalError::file(&self.path, format!("key `{name}`: {e}")))?;
        let n: usize = shape.iter().product();
        let values: Vec<f32> = match t.dtype() {
            DType::F32 => bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            DType::F64 => bytes
                .chunks_exact(8)
                .map(|c| {
                    let mut a = [0u8; 8];
                    a.copy_from_slice(c);
                    f64::from_le_bytes(a) as f32
                })
                .collect(),
            other => {
                return Err(EvalError::file(
                    &self.path,
                    format!("key `{name}` has dtype {other:?}, expected f32 or f64"),
                ));
            }
        };
        if values.len() != n {
            return Err(EvalError::file(
                &self.path,
                format!("key `{name}`: read {} values, expected {n}", values.len()),
            ));
        }
        Ok(values)
    }
    fn describe(&self) -> String {
        format!("pytorch-fid Inception weights from {}", self.path.display())
    }
}
