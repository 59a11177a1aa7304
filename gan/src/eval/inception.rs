//! Inception-v3 exactly as pytorch-fid computes FID features, in Burn (inference only).
//!
//! The network is torchvision's `inception_v3(num_classes=1008, aux_logits=False)` with
//! pytorch-fid's patches: `Mixed_5b/5c/5d` = FIDInceptionA, `6b–6e` = FIDInceptionC, `7b` =
//! FIDInceptionE_1, `7c` = FIDInceptionE_2. The patched blocks' average pools use
//! `count_include_pad=False` (TensorFlow's), and `Mixed_7c`'s pool branch is a **max** pool.
//! Every `BasicConv2d` is conv (no bias) → BatchNorm(eps 0.001, running stats) → ReLU; the
//! BatchNorm is folded into the conv weights and a bias at load time (exact up to f32
//! rounding). Inputs in [0, 1] are resized to 299×299 (bilinear, `align_corners=False`, as
//! `F.interpolate`), mapped to [−1, 1], and the output of `Mixed_7c` is averaged to the 2048-d
//! "pool3" feature.
use burn::tensor::activation::relu;
use burn::tensor::module::{adaptive_avg_pool2d, avg_pool2d, conv2d, max_pool2d};
use burn::tensor::ops::{AvgPoolOptions, ConvOptions, MaxPoolOptions};
use burn::tensor::{Device, Tensor, TensorData};

use super::EvalError;
use super::weights::WeightSource;

/// The network's input side.
pub const INPUT_SIZE: usize = 299;
/// pool3 feature length.
pub const FEATURE_DIM: usize = 2048;
const BN_EPS: f64 = 1e-3;

/// conv → (folded) BatchNorm → ReLU.
#[derive(Clone, Debug)]
struct BasicConv {
    w: Tensor<4>,
    b: Tensor<1>,
    stride: [usize; 2],
    pad: [usize; 2],
}

struct Loader<'a> {
    src: &'a dyn WeightSource,
    dev: &'a Device,
}

impl Loader<'_> {
    fn conv(
        &self,
        name: &str,
        cin: usize,
        cout: usize,
        k: [usize; 2],
        stride: usize,
        pad: [usize; 2],
    ) -> Result<BasicConv, EvalError> {
        let mut w = self
            .src
            .tensor(&format!("{name}.conv.weight"), &[cout, cin, k[0], k[1]])?;
        let bn = |p: &str| self.src.tensor(&format!("{name}.bn.{p}"), &[cout]);
        let (gamma, beta, mean, var) = (
            bn("weight")?,
            bn("bias")?,
            bn("running_mean")?,
            bn("running_var")?,
        );
        let per_out = cin * k[0] * k[1];
        let mut bias = Vec::with_capacity(cout);
        for o in 0..cout {
            if var[o] < 0.0 || !var[o].is_finite() {
                return Err(EvalError::Weights(format!(
                    "{name}.bn.running_var[{o}] = {}, expected a finite value >= 0",
                    var[o]
                )));
            }
            let scale = gamma[o] as f64 / (var[o] as f64 + BN_EPS).sqrt();
            for v in &mut w[o * per_out..(o + 1) * per_out] {
                *v = (*v as f64 * scale) as f32;
            }
            bias.push((beta[o] as f64 - mean[o] as f64 * scale) as f32);
        }
        Ok(BasicConv {
            w: Tensor::from_data(TensorData::new(w, [cout, cin, k[0], k[1]]), self.dev),
            b: Tensor::from_data(TensorData::new(bias, [cout]), self.dev),
            stride: [stride, stride],
            pad,
        })
    }
    fn c1(&self, name: &str, cin: usize, cout: usize) -> Result<BasicConv, EvalError> {
        self.conv(name, cin, cout, [1, 1], 1, [0, 0])
    }
}

impl BasicConv {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let opts = ConvOptions::new(self.stride, self.pad, [1, 1], 1);
        relu(conv2d(x, self.w.clone(), Some(self.b.clone()), opts))
    }
}

fn max_pool(x: Tensor<4>, stride: usize, pad: usize) -> Tensor<4> {
    let o = MaxPoolOptions::new([3, 3])
        .with_stride([stride, stride])
        .with_padding([pad, pad]);
    max_pool2d(x, o)
}

/// 3×3, stride 1, pad 1, padded zeros not counted (pytorch-fid's patch).
fn avg_pool_tf(x: Tensor<4>) -> Tensor<4> {
    let o = AvgPoolOptions::new([3, 3])
        .with_stride([1, 1])
        .with_padding([1, 1])
        .with_count_include_pad(false);
    avg_pool2d(x, o)
}

#[derive(Clone, Debug)]
struct BlockA {
    b1x1: BasicConv,
    b5x5_1: BasicConv,
    b5x5_2: BasicConv,
    b3x3dbl_1: BasicConv,
    b3x3dbl_2: BasicConv,
    b3x3dbl_3: BasicConv,
    pool: BasicConv,
}

impl BlockA {
    fn load(l: &Loader, n: &str, cin: usize, pool_features: usize) -> Result<Self, EvalError> {
        Ok(BlockA {
            b1x1: l.c1(&format!("{n}.branch1x1"), cin, 64)?,
            b5x5_1: l.c1(&format!("{n}.branch5x5_1"), cin, 48)?,
            b5x5_2: l.conv(&format!("{n}.branch5x5_2"), 48, 64, [5, 5], 1, [2, 2])?,
            b3x3dbl_1: l.c1(&format!("{n}.branch3x3dbl_1"), cin, 64)?,
            b3x3dbl_2: l.conv(&format!("{n}.branch3x3dbl_2"), 64, 96, [3, 3], 1, [1, 1])?,
            b3x3dbl_3: l.conv(&format!("{n}.branch3x3dbl_3"), 96, 96, [3, 3], 1, [1, 1])?,
            pool: l.c1(&format!("{n}.branch_pool"), cin, pool_features)?,
        })
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self.b1x1.forward(x.clone());
        let b = self.b5x5_2.forward(self.b5x5_1.forward(x.clone()));
        let c = self
            .b3x3dbl_3
            .forward(self.b3x3dbl_2.forward(self.b3x3dbl_1.forward(x.clone())));
        let d = self.pool.forward(avg_pool_tf(x));
        Tensor::cat(vec![a, b, c, d], 1)
    }
}

/// `Mixed_6a` (torchvision InceptionB, unpatched).
#[derive(Clone, Debug)]
struct BlockB {
    b3x3: BasicConv,
    dbl_1: BasicConv,
    dbl_2: BasicConv,
    dbl_3: BasicConv,
}

impl BlockB {
    fn load(l: &Loader, n: &str, cin: usize) -> Result<Self, EvalError> {
        Ok(BlockB {
            b3x3: l.conv(&format!("{n}.branch3x3"), cin, 384, [3, 3], 2, [0, 0])?,
            dbl_1: l.c1(&format!("{n}.branch3x3dbl_1"), cin, 64)?,
            dbl_2: l.conv(&format!("{n}.branch3x3dbl_2"), 64, 96, [3, 3], 1, [1, 1])?,
            dbl_3: l.conv(&format!("{n}.branch3x3dbl_3"), 96, 96, [3, 3], 2, [0, 0])?,
        })
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self.b3x3.forward(x.clone());
        let b = self
            .dbl_3
            .forward(self.dbl_2.forward(self.dbl_1.forward(x.clone())));
        Tensor::cat(vec![a, b, max_pool(x, 2, 0)], 1)
    }
}

#[derive(Clone, Debug)]
struct BlockC {
    b1x1: BasicConv,
    b7: [BasicConv; 3],
    dbl: [BasicConv; 5],
    pool: BasicConv,
}

impl BlockC {
    fn load(l: &Loader, n: &str, cin: usize, c7: usize) -> Result<Self, EvalError> {
        let row = |name: &str, i: usize, o: usize| {
            l.conv(&format!("{n}.{name}"), i, o, [1, 7], 1, [0, 3])
        };
        let col = |name: &str, i: usize, o: usize| {
            l.conv(&format!("{n}.{name}"), i, o, [7, 1], 1, [3, 0])
        };
        Ok(BlockC {
            b1x1: l.c1(&format!("{n}.branch1x1"), cin, 192)?,
            b7: [
                l.c1(&format!("{n}.branch7x7_1"), cin, c7)?,
                row("branch7x7_2", c7, c7)?,
                col("branch7x7_3", c7, 192)?,
            ],
            dbl: [
                l.c1(&format!("{n}.branch7x7dbl_1"), cin, c7)?,
                col("branch7x7dbl_2", c7, c7)?,
                row("branch7x7dbl_3", c7, c7)?,
                col("branch7x7dbl_4", c7, c7)?,
                row("branch7x7dbl_5", c7, 192)?,
            ],
            pool: l.c1(&format!("{n}.branch_pool"), cin, 192)?,
        })
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self.b1x1.forward(x.clone());
        let b = self.b7.iter().fold(x.clone(), |h, c| c.forward(h));
        let c = self.dbl.iter().fold(x.clone(), |h, c| c.forward(h));
        let d = self.pool.forward(avg_pool_tf(x));
        Tensor::cat(vec![a, b, c, d], 1)
    }
}

/// `Mixed_7a` (torchvision InceptionD, unpatched).
#[derive(Clone, Debug)]
struct BlockD {
    b3x3: [BasicConv; 2],
    b7x7x3: [BasicConv; 4],
}

impl BlockD {
    fn load(l: &Loader, n: &str, cin: usize) -> Result<Self, EvalError> {
        Ok(BlockD {
            b3x3: [
                l.c1(&format!("{n}.branch3x3_1"), cin, 192)?,
                l.conv(&format!("{n}.branch3x3_2"), 192, 320, [3, 3], 2, [0, 0])?,
            ],
            b7x7x3: [
                l.c1(&format!("{n}.branch7x7x3_1"), cin, 192)?,
                l.conv(&format!("{n}.branch7x7x3_2"), 192, 192, [1, 7], 1, [0, 3])?,
                l.conv(&format!("{n}.branch7x7x3_3"), 192, 192, [7, 1], 1, [3, 0])?,
                l.conv(&format!("{n}.branch7x7x3_4"), 192, 192, [3, 3], 2, [0, 0])?,
            ],
        })
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self.b3x3.iter().fold(x.clone(), |h, c| c.forward(h));
        let b = self.b7x7x3.iter().fold(x.clone(), |h, c| c.forward(h));
        Tensor::cat(vec![a, b, max_pool(x, 2, 0)], 1)
    }
}

/// FIDInceptionE_1 (`max_pool == false`) and FIDInceptionE_2 (`true`).
#[derive(Clone, Debug)]
struct BlockE {
    b1x1: BasicConv,
    b3x3_1: BasicConv,
    b3x3_2a: BasicConv,
    b3x3_2b: BasicConv,
    dbl_1: BasicConv,
    dbl_2: BasicConv,
    dbl_3a: BasicConv,
    dbl_3b: BasicConv,
    pool: BasicConv,
    max_pool: bool,
}

impl BlockE {
    fn load(l: &Loader, n: &str, cin: usize, max_pool: bool) -> Result<Self, EvalError> {
        let f = |s: &str| format!("{n}.{s}");
        Ok(BlockE {
            b1x1: l.c1(&f("branch1x1"), cin, 320)?,
            b3x3_1: l.c1(&f("branch3x3_1"), cin, 384)?,
            b3x3_2a: l.conv(&f("branch3x3_2a"), 384, 384, [1, 3], 1, [0, 1])?,
            b3x3_2b: l.conv(&f("branch3x3_2b"), 384, 384, [3, 1], 1, [1, 0])?,
            dbl_1: l.c1(&f("branch3x3dbl_1"), cin, 448)?,
            dbl_2: l.conv(&f("branch3x3dbl_2"), 448, 384, [3, 3], 1, [1, 1])?,
            dbl_3a: l.conv(&f("branch3x3dbl_3a"), 384, 384, [1, 3], 1, [0, 1])?,
            dbl_3b: l.conv(&f("branch3x3dbl_3b"), 384, 384, [3, 1], 1, [1, 0])?,
            pool: l.c1(&f("branch_pool"), cin, 192)?,
            max_pool,
        })
    }
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self.b1x1.forward(x.clone());
        let h = self.b3x3_1.forward(x.clone());
        let b = Tensor::cat(
            vec![self.b3x3_2a.forward(h.clone()), self.b3x3_2b.forward(h)],
            1,
        );
        let h = self.dbl_2.forward(self.dbl_1.forward(x.clone()));
        let c = Tensor::cat(
            vec![self.dbl_3a.forward(h.clone()), self.dbl_3b.forward(h)],
            1,
        );
        let p = if self.max_pool {
            max_pool(x, 1, 1)
        } else {
            avg_pool_tf(x)
        };
        let d = self.pool.forward(p);
        Tensor::cat(vec![a, b, c, d], 1)
    }
}

/// pytorch-fid's Inception-v3 up to the 2048-d pool3 features.
#[derive(Clone, Debug)]
pub struct FidInception {
    stem: [BasicConv; 5],
    mixed_5: [BlockA; 3],
    mixed_6a: BlockB,
    mixed_6: [BlockC; 4],
    mixed_7a: BlockD,
    mixed_7b: BlockE,
    mixed_7c: BlockE,
    dev: Device,
    source: String,
}

impl FidInception {
    /// Build the network from `src` (pytorch-fid's state-dict key names) on `dev`.
    pub fn load(src: &dyn WeightSource, dev: &Device) -> Result<Self, EvalError> {
        let dev = dev.clone().inner();
        let l = Loader { src, dev: &dev };
        Ok(FidInception {
            stem: [
                l.conv("Conv2d_1a_3x3", 3, 32, [3, 3], 2, [0, 0])?,
                l.conv("Conv2d_2a_3x3", 32, 32, [3, 3], 1, [0, 0])?,
                l.conv("Conv2d_2b_3x3", 32, 64, [3, 3], 1, [1, 1])?,
                l.c1("Conv2d_3b_1x1", 64, 80)?,
                l.conv("Conv2d_4a_3x3", 80, 192, [3, 3], 1, [0, 0])?,
            ],
            mixed_5: [
                BlockA::load(&l, "Mixed_5b", 192, 32)?,
                BlockA::load(&l, "Mixed_5c", 256, 64)?,
                BlockA::load(&l, "Mixed_5d", 288, 64)?,
            ],
            mixed_6a: BlockB::load(&l, "Mixed_6a", 288)?,
            mixed_6: [
                BlockC::load(&l, "Mixed_6b", 768, 128)?,
                BlockC::load(&l, "Mixed_6c", 768, 160)?,
                BlockC::load(&l, "Mixed_6d", 768, 160)?,
                BlockC::load(&l, "Mixed_6e", 768, 192)?,
            ],
            mixed_7a: BlockD::load(&l, "Mixed_7a", 768)?,
            mixed_7b: BlockE::load(&l, "Mixed_7b", 1280, false)?,
            mixed_7c: BlockE::load(&l, "Mixed_7c", 2048, true)?,
            source: src.describe(),
            dev,
        })
    }

    /// Where the weights came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Network input [B, 3, 299, 299] in [−1, 1] → pool3 features [B, 2048].
    pub fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let s = &self.stem;
        let x = s[2].forward(s[1].forward(s[0].forward(x)));
        let x = max_pool(x, 2, 0);
        let x = s[4].forward(s[3].forward(x));
        let mut x = max_pool(x, 2, 0);
        for b in &self.mixed_5 {
            x = b.forward(x);
        }
        x = self.mixed_6a.forward(x);
        for b in &self.mixed_6 {
            x = b.forward(x);
        }
        x = self
            .mixed_7c
            .forward(self.mixed_7b.forward(self.mixed_7a.forward(x)));
        let [b, c, _, _] = x.dims();
        adaptive_avg_pool2d(x, [1, 1]).reshape([b, c])
    }

    /// pool3 features of grey images, read as pytorch-fid reads a PNG: PIL `convert('RGB')`
    /// (three equal channels), `ToTensor` (value / 255), then its resize and [−1, 1] scaling.
    pub fn features_gray(&self, images: &[GrayImage<'_>]) -> Result<Vec<Vec<f32>>, EvalError> {
        if images.is_empty() {
            return Ok(Vec::new());
        }
        let n = INPUT_SIZE * INPUT_SIZE;
        let mut data = Vec::with_capacity(images.len() * 3 * n);
        for img in images {
            let unit: Vec<f32> = img.check()?.iter().map(|&v| v as f32 / 255.0).collect();
            let r = resize_bilinear(&unit, img.width, img.height, INPUT_SIZE, INPUT_SIZE);
            let scaled: Vec<f32> = r.iter().map(|v| 2.0 * v - 1.0).collect();
            for _ in 0..3 {
                data.extend_from_slice(&scaled);
            }
        }
        let b = images.len();
        let x = Tensor::<4>::from_data(
            TensorData::new(data, [b, 3, INPUT_SIZE, INPUT_SIZE]),
            &self.dev,
        );
        let f = self
            .forward(x)
            .into_data()
            .convert::<f32>()
            .try_into_vec::<f32>()
            .map_err(|e| EvalError::Features(format!("reading features back: {e:?}")))?;
        Ok(f.chunks(FEATURE_DIM).map(|c| c.to_vec()).collect())
    }
}

/// A grey 8-bit image, top row first.
#[derive(Clone, Copy, Debug)]
pub struct GrayImage<'a> {
    pub width: usize,
    pub height: usize,
    pub pixels: &'a [u8],
}

impl GrayImage<'_> {
    fn check(&self) -> Result<&[u8], EvalError> {
        if self.width == 0 || self.height == 0 || self.pixels.len() != self.width * self.height {
            return Err(EvalError::Features(format!(
                "image {}×{} has {} pixels",
                self.width,
                self.height,
                self.pixels.len()
            )));
        }
        Ok(self.pixels)
    }
}

/// `F.interpolate(mode='bilinear', align_corners=False)` without antialiasing, for one
/// channel (row-major, top row first): source = (dst + 0.5)·in/out − 0.5, clamped at 0.
pub fn resize_bilinear(src: &[f32], w: usize, h: usize, ow: usize, oh: usize) -> Vec<f32> {
    let taps = |n_in: usize, n_out: usize| -> Vec<(usize, usize, f32, f32)> {
        let scale = n_in as f32 / n_out as f32;
        (0..n_out)
            .map(|d| {
                let s = (scale * (d as f32 + 0.5) - 0.5).max(0.0);
                let i0 = (s as usize).min(n_in - 1);
                let i1 = if i0 < n_in - 1 { i0 + 1 } else { i0 };
                let l1 = s - i0 as f32;
                (i0, i1, 1.0 - l1, l1)
            })
            .collect()
    };
    let tx = taps(w, ow);
    let ty = taps(h, oh);
    let mut out = Vec::with_capacity(ow * oh);
    for &(y0, y1, hy0, hy1) in &ty {
        let (r0, r1) = (&src[y0 * w..(y0 + 1) * w], &src[y1 * w..(y1 + 1) * w]);
        for &(x0, x1, wx0, wx1) in &tx {
            out.push(hy0 * (wx0 * r0[x0] + wx1 * r0[x1]) + hy1 * (wx0 * r1[x0] + wx1 * r1[x1]));
        }
    }
    out
}
