//! CPU kernels for Flex, each beside the op it serves, and the choice between them.
//!
//! * [`norm_act`]: instance norm + (leaky) ReLU, the blur-pool and the upsampling, with
//!   hand-written backwards (one backend extension);
//! * [`fused_conv`]: the training convs (row split, im2col) with their backwards;
//! * [`winograd`], [`direct_conv`]: the inference convs;
//! * [`flex`], `gemm`: tensor helpers and matrix products they share.
//!
//! Here: [`conv_forward`] and [`conv_reflect`], which pick a formulation per conv, the composed
//! Burn forms they fall back to on other backends, and the process-wide switches
//! (`GANSLAM_BURN_OPS`, [`set_inference_fast_paths`]).
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use burn::tensor::module::conv2d;
use burn::tensor::ops::{ConvOptions, PadMode};

use crate::nets::reflect;

pub mod direct_conv;
pub mod flex;
pub mod fused_conv;
mod gemm;
pub mod norm_act;
pub mod winograd;

/// Zero padding by `pad` on both spatial axes (none for 0).
fn zero_pad(x: Tensor<4>, pad: usize) -> Tensor<4> {
    if pad > 0 {
        x.pad([(pad, pad), (pad, pad)], PadMode::Constant(0.0))
    } else {
        x
    }
}

/// A stride-1 conv with zero padding `pad` as im2col and one matmul: `W[Co, Ci·k²]` times the
/// `k²` shifted views of the padded input stacked to `[Ci·k², B·Ho·Wo]`.
///
/// Same math as `Conv2d::forward` with these weights (test `conv_paths_match_flex_conv`). On
/// Flex its forward is slower than Flex's own conv (the stacked slices are copies), but its
/// backward is one matmul per operand plus the slices' scatter, where Burn's generic conv
/// backward computes the weight gradient as a conv whose kernel is the whole output gradient;
/// [`conv_forward`] uses it where that trade wins.
pub fn conv2d_gemm(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    pad: usize,
) -> Tensor<4> {
    let [b, ci, h, w] = x.dims();
    let [co, _, k, _] = weight.dims();
    let (ho, wo) = (h + 2 * pad + 1 - k, w + 2 * pad + 1 - k);
    // Channels first, so the columns of all images form one matrix and one matmul covers the batch.
    let x = zero_pad(x.swap_dims(0, 1), pad);
    let mut taps = Vec::with_capacity(k * k);
    for ky in 0..k {
        for kx in 0..k {
            taps.push(x.clone().slice([0..ci, 0..b, ky..ky + ho, kx..kx + wo]));
        }
    }
    // [Ci, k², B, Ho, Wo]: row ci·k² + ky·k + kx, as the weight's [Co, Ci, k, k] layout.
    let cols = Tensor::stack::<5>(taps, 1).reshape([ci * k * k, b * ho * wo]);
    let y = weight.reshape([co, ci * k * k]).matmul(cols);
    let y = match bias {
        Some(bias) => y + bias.reshape([co, 1]),
        None => y,
    };
    y.reshape([co, b, ho, wo]).swap_dims(0, 1)
}

/// A stride-1 conv with zero padding `pad` as the `k` width-shifted views of the padded input
/// stacked to `[B, Ci·k, Hp·Wo]`, one matmul per image with the weight as `[Co·k, Ci·k]` (rows: output
/// channel and kernel row), and the sum of the `k` height-shifted row blocks of that product.
///
/// Same math as `Conv2d::forward` (test `conv_paths_match_flex_conv`). It materialises
/// `(Ci + Co)·k` values per output pixel where im2col ([`conv2d_gemm`], and Flex's own conv)
/// materialises `Ci·k²`, and its backward is two matmuls plus scatters of that size: for CUT's
/// 7×7 head (16 → 1 channels) 7× less memory traffic, which is what that conv is bound by.
pub fn conv2d_rows(
    x: Tensor<4>,
    weight: Tensor<4>,
    bias: Option<Tensor<1>>,
    pad: usize,
) -> Tensor<4> {
    let [b, ci, h, w] = x.dims();
    let [co, _, k, _] = weight.dims();
    let (hp, wp) = (h + 2 * pad, w + 2 * pad);
    let (ho, wo) = (hp + 1 - k, wp + 1 - k);
    let x = zero_pad(x, pad);
    let taps = (0..k)
        .map(|kx| x.clone().slice([0..b, 0..ci, 0..hp, kx..kx + wo]))
        .collect();
    // [B, Ci, k, Hp, Wo]: row ci·k + kx, as the columns of the weight's [Co, ky, Ci, kx] view;
    // batch-major, so neither end needs a batch/channel transpose.
    let cols = Tensor::stack::<5>(taps, 2).reshape([b, ci * k, hp * wo]);
    let z = weight
        .swap_dims(1, 2)
        .reshape([1, co * k, ci * k])
        .matmul(cols)
        .reshape([b, co, k, hp, wo]);
    let mut y = z.clone().slice([0..b, 0..co, 0..1, 0..ho, 0..wo]);
    for ky in 1..k {
        y = y + z
            .clone()
            .slice([0..b, 0..co, ky..ky + 1, ky..ky + ho, 0..wo]);
    }
    let y = y.reshape([b, co, ho, wo]);
    match bias {
        Some(bias) => y + bias.reshape([1, co, 1, 1]),
        None => y,
    }
}

/// Input channels up to which a training conv takes the fused im2col rather than the fused row
/// split on Flex: with one input channel the row split's matmul output (`Co·k` rows) dwarfs its
/// input, and im2col's `Ci·k²` columns are few (`conv_probe`: G's 7×7 stem 29 ms composed im2col
/// against 44 ms fused rows, forward + backward).
const FUSED_MIN_IN: usize = 4;

/// Output channels a conv is widened to (zero filters, sliced off again) so that Flex computes
/// its weight gradient with im2col + gemm rather than its small-channel direct path.
const WIDE_OUT: usize = 17;

/// Largest im2col matrix (elements) for which [`conv2d_gemm`] trains faster than Flex's conv:
/// there the single matmul backward beats Flex's per-channel weight-gradient gemms with a
/// 9-wide output; above it the k² slice copies of the input dominate (measured with
/// `examples/conv_probe.rs`: 64→64 at 24² 7.0 → 5.5 ms, 32→64 at 48² 15 → 13 ms forward +
/// backward, 64→32 at 48², 2.7 M elements, no gain).
const GEMM_MAX_COLS: usize = 1 << 21;

/// The zero padding of `c` when it is a plain stride-1 conv whose weight is being trained: the
/// convs [`conv_forward`] and [`conv_reflect`] may reformulate.
fn trainable_pad(c: &Conv2d) -> Option<usize> {
    plain_pad(c).filter(|_| c.weight.val().is_require_grad())
}

/// The zero padding of `c` when it is a plain conv (stride 1, dilation 1, one group, the same
/// padding on all four sides); `None` otherwise. The convs the fast paths may reformulate.
pub(crate) fn plain_pad(c: &Conv2d) -> Option<usize> {
    let pad = match c.padding {
        PaddingConfig2d::Valid => 0,
        PaddingConfig2d::Explicit(t, l, bo, r) if t == l && t == bo && t == r => t,
        _ => return None,
    };
    let plain = c.groups == 1 && c.stride == [1, 1] && c.dilation == [1, 1];
    plain.then_some(pad)
}

/// `conv_forward(c, reflect(x, p))` for a conv without padding of its own. When training on
/// Flex the reflection is read inside the fused row split (`fused_conv`), which saves the
/// padded copy and its backward (two concatenations, then slices of the gradient).
pub fn conv_reflect(c: &Conv2d, x: Tensor<4>, p: usize) -> Tensor<4> {
    let w = c.weight.val();
    if trainable_pad(c) == Some(0) && w.dims()[1] > FUSED_MIN_IN {
        let bias = c.bias.as_ref().map(|b| b.val());
        if let Some(y) = fused_conv::conv_rows(&x, &w, bias.as_ref(), p, true) {
            return y;
        }
    }
    if let Some(y) = direct_conv::conv_reflect(c, &x, p) {
        return y;
    }
    conv_forward(c, reflect(x, p))
}

/// `c.forward(x)` for the stride-1, symmetric-zero-padding convs of these nets, choosing the
/// formulation that trains fastest on Flex; every choice gives the same values and gradients to
/// float rounding (test `conv_paths_match_flex_conv`).
///
/// Why: Burn computes a conv's weight gradient as a conv over the swapped batch and channel
/// axes, i.e. with `batch` input channels and a k×k output. With batch ≤ 4 and ≤ 16 output
/// channels Flex sends that to its small-channel direct kernel, which vectorises along a k-wide
/// output row: CUT's 32→16 up-conv at 96² took 130 ms forward + backward, 37 ms widened (it
/// now takes the row split, which avoids that weight-gradient conv altogether).
/// Per shape, measured on the 2-core box (`examples/conv_probe.rs`):
/// * no weight gradient (inference, the frozen D): Flex's conv, the fastest forward;
/// * training on Flex: the fused ops of [`fused_conv`], the row split for more than
///   [`FUSED_MIN_IN`] inputs and im2col otherwise: forward + backward up to 2.4× faster than
///   the composed forms below (CUT's 16 → 32 conv at 96²: 80 → 34 ms), the small D convs
///   within ±1 ms;
///
/// and, composed of Burn ops, for other backends (or with `GANSLAM_BURN_OPS=conv`):
/// * no more outputs than inputs (residual blocks, up-convs, the heads of G and D):
///   [`conv2d_rows`], which moves `(Ci + Co)·k` values per pixel instead of `Ci·k²` (the 7×7
///   16 → 1 head at 102²: 127 → 46 ms; 32 → 16 at 96²: 110 → 55 ms);
/// * im2col matrix ≤ [`GEMM_MAX_COLS`], or batch ≤ 4 with ≤ 16 outputs and ≤ 4 inputs:
///   [`conv2d_gemm`];
/// * batch ≤ 4 with 8–16 output channels (more than inputs, so not row-split): widened to
///   [`WIDE_OUT`] zero filters (sliced off again), which costs at most 2× the forward but
///   leaves the small-channel path;
/// * otherwise Flex's conv.
pub fn conv_forward(c: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    let w = c.weight.val();
    let [co, ci, k, _] = w.dims();
    let b = x.dims()[0];
    let Some(pad) = trainable_pad(c) else {
        if let Some(y) = winograd::conv(c, &x).or_else(|| direct_conv::conv(c, &x)) {
            return y;
        }
        return c.forward(x);
    };
    let bias = c.bias.as_ref().map(|b| b.val());
    let fused = if ci > FUSED_MIN_IN {
        fused_conv::conv_rows(&x, &w, bias.as_ref(), pad, false)
    } else {
        fused_conv::conv_im2col(&x, &w, bias.as_ref(), pad)
    };
    if let Some(y) = fused {
        return y;
    }
    if co <= ci {
        return conv2d_rows(x, w, bias, pad);
    }
    let [_, _, h, wd] = x.dims();
    let cols = ci * k * k * b * (h + 2 * pad + 1 - k) * (wd + 2 * pad + 1 - k);
    if cols <= GEMM_MAX_COLS {
        return conv2d_gemm(x, w, bias, pad);
    }
    if b > 4 || co > 16 {
        return c.forward(x);
    }
    if ci <= 4 {
        return conv2d_gemm(x, w, bias, pad);
    }
    if co < 8 {
        return c.forward(x);
    }
    let dev = w.device();
    let w = Tensor::cat(vec![w, Tensor::zeros([WIDE_OUT - co, ci, k, k], &dev)], 0);
    let bias = bias.map(|b| Tensor::cat(vec![b, Tensor::zeros([WIDE_OUT - co], &dev)], 0));
    conv2d(x, w, bias, ConvOptions::new([1, 1], [pad, pad], [1, 1], 1)).narrow(1, 0, co)
}

/// Whether the fused op `what` (`norm`, `conv`, `blur`, `act`; at inference also `winograd`,
/// `direct`, `up`, or `infer` for all of those) runs: on unless the benchmark override
/// `GANSLAM_BURN_OPS` (a comma-separated list of those names, or `all`) asks for Burn's
/// composed ops instead, which compares the two paths in one binary. Read once per process.
pub(crate) fn fused(what: &str) -> bool {
    static OFF: OnceLock<Vec<String>> = OnceLock::new();
    let off = OFF.get_or_init(|| {
        std::env::var("GANSLAM_BURN_OPS")
            .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
            .unwrap_or_default()
    });
    !off.iter().any(|o| o == "all" || o == what)
}

/// 0: not yet decided (read `GANSLAM_BURN_OPS`), 1: on, 2: off.
static INFERENCE_FAST: AtomicU8 = AtomicU8::new(0);

/// Whether the inference fast path `what` runs on untracked tensors: the Winograd and direct
/// convs (`winograd`, `direct`), the upsampling (`up`), and the fused norm, blur and activation
/// (`norm`, `blur`, `act`). On unless `GANSLAM_BURN_OPS` names `what`, `infer` or `all`, or
/// [`set_inference_fast_paths`] switched them all off.
pub(crate) fn inference_fast(what: &str) -> bool {
    let on = match INFERENCE_FAST.load(Ordering::Relaxed) {
        0 => {
            let on = fused("infer");
            INFERENCE_FAST.store(if on { 1 } else { 2 }, Ordering::Relaxed);
            on
        }
        s => s == 1,
    };
    on && fused(what)
}

/// Switch every inference fast path on or off for the whole process, so a benchmark compares
/// them with Burn's ops in one run. Off, a generator's untracked pass is Burn's ops only.
pub fn set_inference_fast_paths(on: bool) {
    INFERENCE_FAST.store(if on { 1 } else { 2 }, Ordering::Relaxed);
}
