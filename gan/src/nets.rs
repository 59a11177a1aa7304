//! CUT's ResNet generator and antialiased PatchGAN discriminator (layer tables in
//! `cut_qsattn.md` §1–§3), with CUT's sequential layer indices so `nce_layers` mean the same.
use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Initializer, InstanceNorm, InstanceNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::module::{conv2d, interpolate};
use burn::tensor::ops::{ConvOptions, InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor, TensorData};

use crate::config::{InitType, ModelConfig};
use crate::kernels::norm_act::{self, norm_act};
use crate::kernels::{conv_forward, conv_reflect};

/// Number of modules in CUT's `ResnetGenerator` sequential for `n_blocks` residual blocks.
pub fn generator_len(n_blocks: usize) -> usize {
    23 + n_blocks
}

/// Index of the last residual block: the end of the encoder that NCE may tap.
pub fn last_encoder_layer(n_blocks: usize) -> usize {
    11 + n_blocks
}

pub(crate) fn initializer(init: InitType, gain: f64) -> Initializer {
    match init {
        InitType::Xavier => Initializer::XavierNormal { gain },
        InitType::Normal => Initializer::Normal {
            mean: 0.0,
            std: gain,
        },
    }
}

/// A conv with zero padding `pad`, CUT's weight init and a zero bias (Burn would init the bias
/// with the weight initializer; CUT zeroes it).
pub(crate) fn conv(
    cin: usize,
    cout: usize,
    k: usize,
    pad: usize,
    init: &Initializer,
    dev: &Device,
) -> Conv2d {
    let mut c = Conv2dConfig::new([cin, cout], [k, k])
        .with_padding(PaddingConfig2d::Explicit(pad, pad, pad, pad))
        .with_initializer(init.clone())
        .init(dev);
    c.bias = Some(Param::from_tensor(Tensor::zeros([cout], dev)));
    c
}

fn inorm(c: usize, dev: &Device) -> InstanceNorm {
    // CUT: InstanceNorm2d(affine=False); Burn defaults to affine=true.
    InstanceNormConfig::new(c).with_affine(false).init(dev)
}

/// Reflect padding by `p` on both spatial axes: `x.pad(.., PadMode::Reflect)`'s values exactly
/// (test `reflect_pad_is_burns_reflect_pad`), built as one concatenation per axis. Burn's pad
/// writes each border into a zero tensor with slice-assigns, whose backward is several
/// full-size copies; this is ≈ 2× faster forward + backward on Flex (`examples/ops_probe.rs`:
/// 16 → 8 ms at 2×32×96²).
pub fn reflect(x: Tensor<4>, p: usize) -> Tensor<4> {
    let axis = |x: Tensor<4>, d: usize| {
        let n = x.dims()[d];
        let (a, b) = (x.clone().narrow(d, 1, p), x.clone().narrow(d, n - 1 - p, p));
        // A 1-wide border needs no flip.
        let (a, b) = if p > 1 {
            (a.flip([d]), b.flip([d]))
        } else {
            (a, b)
        };
        Tensor::cat(vec![a, x, b], d)
    };
    if p == 0 {
        return x;
    }
    axis(axis(x, 3), 2)
}

/// CUT `Downsample(filt_size=3)`: reflect-pad 1, depthwise [1,2,1]⊗[1,2,1]/16 blur, stride 2.
pub fn blur_down(x: Tensor<4>) -> Tensor<4> {
    // Training on Flex: one fused op (no padded copy; a direct 9-tap gather and its transpose).
    if let Some(y) = norm_act::blur_down(&x) {
        return y;
    }
    let [_, c, _, _] = x.dims();
    let f = [1.0f32, 2.0, 1.0];
    let mut k = Vec::with_capacity(9 * c);
    for _ in 0..c {
        for a in f {
            for b in f {
                k.push(a * b / 16.0);
            }
        }
    }
    let w = Tensor::<4>::from_data(TensorData::new(k, [c, 1, 3, 3]), &x.device());
    let x = reflect(x, 1);
    conv2d(x, w, None, ConvOptions::new([2, 2], [0, 0], [1, 1], c))
}

/// CUT `Upsample(filt_size=4, repl)`: exactly bilinear ×2 with half-pixel centres and edge
/// clamping (`cut_qsattn.md` Appendix B), so it is computed as that interpolation.
pub fn blur_up(x: Tensor<4>) -> Tensor<4> {
    // Inference on Flex: one pass per plane.
    if let Some(y) = norm_act::upsample2x(&x) {
        return y;
    }
    let [_, _, h, w] = x.dims();
    let mut o = InterpolateOptions::new(InterpolateMode::Bilinear);
    o.align_corners = false;
    o.output_size = Some([2 * h, 2 * w]);
    interpolate(x, o)
}

/// `x + IN(conv(pad(ReLU(IN(conv(pad(x)))))))`, no ReLU after the sum.
#[derive(Module, Debug)]
pub struct ResnetBlock {
    c1: Conv2d,
    n1: InstanceNorm,
    c2: Conv2d,
    n2: InstanceNorm,
}

impl ResnetBlock {
    fn new(c: usize, init: &Initializer, dev: &Device) -> Self {
        ResnetBlock {
            c1: conv(c, c, 3, 0, init, dev),
            n1: inorm(c, dev),
            c2: conv(c, c, 3, 0, init, dev),
            n2: inorm(c, dev),
        }
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let h = norm_act(&self.n1, conv_reflect(&self.c1, x.clone(), 1), 0.0);
        x + norm_act(&self.n2, conv_reflect(&self.c2, h, 1), 1.0)
    }
}

/// CUT's `ResnetGenerator` (antialiased down/up, reflect padding, IN without affine, tanh).
#[derive(Module, Debug)]
pub struct Generator {
    stem: Conv2d,
    stem_n: InstanceNorm,
    down1: Conv2d,
    down1_n: InstanceNorm,
    down2: Conv2d,
    down2_n: InstanceNorm,
    blocks: Vec<ResnetBlock>,
    up1: Conv2d,
    up1_n: InstanceNorm,
    up2: Conv2d,
    up2_n: InstanceNorm,
    head: Conv2d,
    /// `model.input_skip`: the output is `tanh(head + input_skip·input)` (0 = CUT).
    #[module(skip)]
    input_skip: f64,
    /// Output channels: the skip adds the first `output_nc` input channels (the map, not the
    /// time channel).
    #[module(skip)]
    output_nc: usize,
}

impl Generator {
    pub fn new(cfg: &ModelConfig, init: InitType, gain: f64, dev: &Device) -> Self {
        let i = initializer(init, gain);
        let g = cfg.ngf;
        Generator {
            stem: conv(cfg.in_channels(), g, 7, 0, &i, dev),
            stem_n: inorm(g, dev),
            down1: conv(g, 2 * g, 3, 1, &i, dev),
            down1_n: inorm(2 * g, dev),
            down2: conv(2 * g, 4 * g, 3, 1, &i, dev),
            down2_n: inorm(4 * g, dev),
            blocks: (0..cfg.n_blocks)
                .map(|_| ResnetBlock::new(4 * g, &i, dev))
                .collect(),
            up1: conv(4 * g, 2 * g, 3, 1, &i, dev),
            up1_n: inorm(2 * g, dev),
            up2: conv(2 * g, g, 3, 1, &i, dev),
            up2_n: inorm(g, dev),
            head: conv(g, cfg.output_nc, 7, 0, &i, dev),
            input_skip: cfg.input_skip,
            output_nc: cfg.output_nc,
        }
    }

    pub fn n_layers(&self) -> usize {
        generator_len(self.blocks.len())
    }

    /// Module `idx` of CUT's sequential.
    fn layer(&self, idx: usize, x: Tensor<4>) -> Tensor<4> {
        let nb = self.blocks.len();
        match idx {
            0 => reflect(x, 3),
            1 => conv_forward(&self.stem, x),
            2 => self.stem_n.forward(x),
            3 | 6 | 10 => relu(x),
            4 => conv_forward(&self.down1, x),
            5 => self.down1_n.forward(x),
            7 | 11 => blur_down(x),
            8 => conv_forward(&self.down2, x),
            9 => self.down2_n.forward(x),
            i if i >= 12 && i < 12 + nb => self.blocks[i - 12].forward(x),
            i => match i - 12 - nb {
                0 | 4 => blur_up(x),
                1 => conv_forward(&self.up1, x),
                2 => self.up1_n.forward(x),
                3 | 7 => relu(x),
                5 => conv_forward(&self.up2, x),
                6 => self.up2_n.forward(x),
                8 => reflect(x, 3),
                9 => conv_forward(&self.head, x),
                _ => x.tanh(),
            },
        }
    }

    /// The translated image, in [-1, 1].
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.forward_with_taps(x, &[]).0
    }

    /// The last layer (tanh), with the optional input skip added before it.
    fn output(&self, h: Tensor<4>, input: Option<Tensor<4>>) -> Tensor<4> {
        match input {
            Some(x) => (h + x.mul_scalar(self.input_skip)).tanh(),
            None => h.tanh(),
        }
    }

    /// The full pass, also returning the outputs of `layers` (CUT's `forward(x, layers)`).
    pub fn forward_with_taps(&self, x: Tensor<4>, layers: &[usize]) -> (Tensor<4>, Vec<Tensor<4>>) {
        let input = (self.input_skip != 0.0).then(|| x.clone().narrow(1, 0, self.output_nc));
        let last = self.n_layers() - 1;
        let (x, mut feats) = self.run(x, layers, last);
        let x = self.output(x, input);
        if layers.contains(&last) {
            feats.push(x.clone());
        }
        (x, feats)
    }

    /// CUT's `encode_only` pass: the outputs of `layers` (ascending), stopping after the last.
    pub fn encode(&self, x: Tensor<4>, layers: &[usize]) -> Vec<Tensor<4>> {
        let Some(&last) = layers.last() else {
            return Vec::new();
        };
        self.run(x, layers, last.min(self.n_layers() - 1) + 1).1
    }

    /// Layers `0..end`, with the outputs of those in `layers`. A norm followed by its ReLU runs
    /// as one [`norm_act`], and the head's reflect pad and conv as one [`conv_reflect`], unless
    /// the first layer's own output is tapped.
    fn run(&self, x: Tensor<4>, layers: &[usize], end: usize) -> (Tensor<4>, Vec<Tensor<4>>) {
        let mut feats = Vec::with_capacity(layers.len());
        let mut x = x;
        let mut i = 0;
        while i < end {
            let pair = i + 1 < end && !layers.contains(&i);
            let head_pad = i == self.blocks.len() + 20;
            match self.norm_before_relu(i).filter(|_| pair) {
                Some(n) => {
                    x = norm_act(n, x, 0.0);
                    i += 1;
                }
                None if pair && head_pad => {
                    x = conv_reflect(&self.head, x, 3);
                    i += 1;
                }
                None => x = self.layer(i, x),
            }
            if layers.contains(&i) {
                feats.push(x.clone());
            }
            i += 1;
        }
        (x, feats)
    }

    /// The norm of layer `idx` when layer `idx + 1` is its ReLU.
    fn norm_before_relu(&self, idx: usize) -> Option<&InstanceNorm> {
        let nb = self.blocks.len();
        match idx {
            2 => Some(&self.stem_n),
            5 => Some(&self.down1_n),
            9 => Some(&self.down2_n),
            i if i == 14 + nb => Some(&self.up1_n),
            i if i == 18 + nb => Some(&self.up2_n),
            _ => None,
        }
    }

    /// Channels of the tapped tensors (needed to build the MLP head eagerly).
    pub fn tap_channels(cfg: &ModelConfig, layers: &[usize]) -> Vec<usize> {
        let g = cfg.ngf;
        layers
            .iter()
            .map(|&l| match l {
                0 => cfg.in_channels(),
                1..=3 => g,
                4..=7 => 2 * g,
                _ => 4 * g,
            })
            .collect()
    }
}

/// CUT's `NLayerDiscriminator` (antialiased, IN, LeakyReLU 0.2, no sigmoid: LSGAN).
#[derive(Module, Debug)]
pub struct Discriminator {
    first: Conv2d,
    mids: Vec<Conv2d>,
    mid_norms: Vec<InstanceNorm>,
    last: Conv2d,
    last_n: InstanceNorm,
    out: Conv2d,
}

impl Discriminator {
    pub fn new(cfg: &ModelConfig, init: InitType, gain: f64, dev: &Device) -> Self {
        let i = initializer(init, gain);
        let ndf = cfg.ndf;
        let mut mids = Vec::new();
        let mut mid_norms = Vec::new();
        let mut c = ndf;
        for n in 1..cfg.n_layers_d {
            let co = ndf * (1usize << n).min(8);
            mids.push(conv(c, co, 4, 1, &i, dev));
            mid_norms.push(inorm(co, dev));
            c = co;
        }
        let co = ndf * (1usize << cfg.n_layers_d).min(8);
        Discriminator {
            first: conv(cfg.input_nc, ndf, 4, 1, &i, dev),
            mids,
            mid_norms,
            last: conv(c, co, 4, 1, &i, dev),
            last_n: inorm(co, dev),
            out: conv(co, 1, 4, 1, &i, dev),
        }
    }

    /// Raw patch scores (30×30 for a 256² input with 3 layers).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut h = blur_down(norm_act::leaky_relu(conv_forward(&self.first, x), 0.2));
        for (c, n) in self.mids.iter().zip(&self.mid_norms) {
            h = blur_down(norm_act(n, conv_forward(c, h), 0.2));
        }
        let h = norm_act(&self.last_n, conv_forward(&self.last, h), 0.2);
        conv_forward(&self.out, h)
    }
}
