//! Instance norm (no affine) followed by a (leaky) ReLU, and CUT's blur-pool downsampling, as
//! differentiable ops with hand-written backwards, for training on Flex (the row-split conv is
//! in [`super::fused_conv`]).
//!
//! Why: Burn's `InstanceNorm` is a group norm composed of eight tensor ops (two reductions, a
//! broadcast subtract and divide, a square, a sqrt, …), and autodiff records each of them, so
//! one norm + activation costs about a dozen full passes over the activations forward and
//! backward, each a fresh allocation and, on Flex, single-threaded. Here the forward is two
//! passes (statistics, then the normalised values), the backward two (two sums, then the input
//! gradient), and both run the `[batch, channel]` planes in parallel on rayon. The blur-pool
//! reads its reflect padding in place instead of concatenating a padded copy, and its backward
//! is the direct transpose instead of Flex's transposed conv.
//!
//! Reached through Burn's `backend_extension` (Flex, and Autodiff over Flex). The ops run on
//! f32 tensors on Flex, tracked or not (inference gains the same two passes; with the Winograd
//! convs of [`super::winograd`] a cleaned map differs from Burn's ops by float rounding only);
//! other dtypes and other backends keep Burn's ops. Every plane is computed by one task in a fixed
//! order, so results do not depend on the thread count. Values and gradients agree with the
//! composed ops to float rounding (tests in `tests/fast_paths.rs`).
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::ModuleOps;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, Flex, backend_extension};
use burn::nn::InstanceNorm;
use burn::tensor::Tensor;
use burn::tensor::activation::relu;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use rayon::prelude::*;

use super::flex::{contiguous, on_flex_f32, tensor, values, zeroed};
use super::{fused, inference_fast};

#[backend_extension(Flex, Autodiff)]
pub trait NormActBackend: Backend {
    /// `act(IN(x))` over each `[b, c]` plane of a `[B, C, ...]` tensor, where `act(v)` is `v`
    /// for `v > 0` and `slope · v` otherwise (`slope` 1: no activation, 0: ReLU).
    fn norm_act(x: FloatTensor<Self>, eps: f32, slope: f32) -> FloatTensor<Self>;
    /// CUT's antialiased downsampling of a `[B, C, H, W]` tensor: reflect pad 1, the
    /// `[1,2,1]⊗[1,2,1]/16` blur, stride 2 (`nets::blur_down`).
    fn blur_down(x: FloatTensor<Self>) -> FloatTensor<Self>;
    /// `act(x)` elementwise, `act` as in [`NormActBackend::norm_act`].
    fn leaky_relu(x: FloatTensor<Self>, slope: f32) -> FloatTensor<Self>;
    /// CUT's antialiased ×2 upsampling of a `[B, C, H, W]` tensor: bilinear with half-pixel
    /// centres and edge clamping (`nets::blur_up`).
    fn upsample2x(x: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// `act(x)` (`slope` 0: ReLU, else LeakyReLU): the fused op on f32 tensors on Flex
/// (branch-free and on rayon; Burn's is a compare, a multiply and a masked select, each a pass
/// forward and backward), Burn's activation otherwise.
pub fn leaky_relu<const D: usize>(x: Tensor<D>, slope: f32) -> Tensor<D> {
    if on_flex_f32(&x) && (x.is_tracked() || inference_fast("act")) && fused("act") {
        return Tensor::from_dispatch(<Dispatch as NormActBackend>::leaky_relu(
            x.into_dispatch(),
            slope,
        ));
    }
    burn_act(x, slope)
}

/// `act(x)` with Burn's own activations (identity for `slope` 1).
fn burn_act<const D: usize>(x: Tensor<D>, slope: f32) -> Tensor<D> {
    if slope == 1.0 {
        x
    } else if slope == 0.0 {
        relu(x)
    } else {
        burn::tensor::activation::leaky_relu(x, f64::from(slope))
    }
}

/// [`crate::nets::blur_down`] as the fused op when `x` is an f32 tensor on Flex of at
/// least 2×2; `None` otherwise.
pub fn blur_down(x: &Tensor<4>) -> Option<Tensor<4>> {
    let [_, _, h, w] = x.dims();
    let untracked_off = !x.is_tracked() && !inference_fast("blur");
    if !(on_flex_f32(x) && h >= 2 && w >= 2) || untracked_off || !fused("blur") {
        return None;
    }
    Some(Tensor::from_dispatch(
        <Dispatch as NormActBackend>::blur_down(x.clone().into_dispatch()),
    ))
}

/// [`crate::nets::blur_up`] as one pass per plane on an untracked f32 tensor on Flex; `None`
/// otherwise (training keeps Burn's interpolate and its backward).
///
/// Why: Flex's bilinear interpolate took 100 and 190 ms of the ngf-64 generator's 256² pass
/// on one thread, a tenth of it.
pub fn upsample2x(x: &Tensor<4>) -> Option<Tensor<4>> {
    if !on_flex_f32(x) || x.is_tracked() || !inference_fast("up") {
        return None;
    }
    Some(Tensor::from_dispatch(
        <Dispatch as NormActBackend>::upsample2x(x.clone().into_dispatch()),
    ))
}

/// `act(norm(x))` with `act` as in [`NormActBackend::norm_act`]: the fused op where it applies
/// (see the module docs), `norm.forward` and Burn's activation otherwise.
pub fn norm_act<const D: usize>(norm: &InstanceNorm, x: Tensor<D>, slope: f32) -> Tensor<D> {
    if takes_fused_op(norm, &x) {
        let eps = norm.epsilon as f32;
        return Tensor::from_dispatch(<Dispatch as NormActBackend>::norm_act(
            x.into_dispatch(),
            eps,
            slope,
        ));
    }
    burn_act(norm.forward(x), slope)
}

/// Whether [`norm_act`] runs the fused op on `x`: an f32 tensor on Flex, no affine.
pub fn takes_fused_op<const D: usize>(norm: &InstanceNorm, x: &Tensor<D>) -> bool {
    let untracked_off = !x.is_tracked() && !inference_fast("norm");
    !norm.affine && on_flex_f32(x) && !untracked_off && fused("norm")
}

impl NormActBackend for Flex {
    fn norm_act(x: FlexTensor, eps: f32, slope: f32) -> FlexTensor {
        forward_output(&x, eps, slope)
    }

    fn blur_down(x: FlexTensor) -> FlexTensor {
        blur_forward(&x)
    }

    fn leaky_relu(x: FlexTensor, slope: f32) -> FlexTensor {
        map_elems(&x, |v| act(v, slope))
    }

    fn upsample2x(x: FlexTensor) -> FlexTensor {
        upsample_forward(&x)
    }
}

/// Source index and weight of the two taps of output `i` of a ×2 half-pixel bilinear upsampling
/// of `len` values: source position `i/2 − 1/4`, so 3/4 of `i/2` and 1/4 of its neighbour on
/// the side of `i`'s parity, clamped at the ends (where both taps are the edge value).
#[inline(always)]
fn up_taps(i: usize, len: usize) -> (usize, usize) {
    let j = i / 2;
    let n = if i.is_multiple_of(2) {
        j.saturating_sub(1)
    } else {
        (j + 1).min(len - 1)
    };
    (j, n)
}

/// [`NormActBackend::upsample2x`] on Flex: rows, then columns, one task per plane.
fn upsample_forward(x: &FlexTensor) -> FlexTensor {
    let shape = x.layout().shape();
    let (b, c, h, w) = (shape[0], shape[1], shape[2], shape[3]);
    let x = contiguous(x);
    let xs = values(&x);
    let (ho, wo) = (2 * h, 2 * w);
    let mut y = zeroed(b * c * ho * wo);
    if h == 0 || w == 0 {
        return tensor(y, vec![b, c, ho, wo]);
    }
    y.par_chunks_mut(ho * wo)
        .zip(xs.par_chunks(h * w))
        .for_each_init(
            || vec![0f32; w],
            |row, (out, plane)| {
                for (oy, dst) in out.chunks_exact_mut(wo).enumerate() {
                    let (j, n) = up_taps(oy, h);
                    let (a, bn) = (&plane[j * w..][..w], &plane[n * w..][..w]);
                    for ((r, &a), &bn) in row.iter_mut().zip(a).zip(bn) {
                        *r = 0.75 * a + 0.25 * bn;
                    }
                    for (ox, d) in dst.iter_mut().enumerate() {
                        let (j, n) = up_taps(ox, w);
                        *d = 0.75 * row[j] + 0.25 * row[n];
                    }
                }
            },
        );
    tensor(y, vec![b, c, ho, wo])
}

/// `f` of every value of `x`, on rayon in fixed chunks.
fn map_elems(x: &FlexTensor, f: impl Fn(f32) -> f32 + Sync) -> FlexTensor {
    let shape = x.layout().shape().clone();
    let x = contiguous(x);
    let xs = values(&x);
    let mut y = zeroed(xs.len());
    y.par_chunks_mut(1 << 14)
        .zip(xs.par_chunks(1 << 14))
        .for_each(|(o, x)| {
            for (o, &v) in o.iter_mut().zip(x) {
                *o = f(v);
            }
        });
    tensor(y, shape)
}

#[derive(Debug)]
struct ActGrad;

impl Backward<Flex, 1> for ActGrad {
    /// The input and the slope.
    type State = (FlexTensor, f32);

    fn backward(self, ops: Ops<(FlexTensor, f32), 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [parent] = ops.parents;
        let grad = contiguous(&grads.consume::<Flex>(&ops.node));
        if let Some(parent) = parent {
            let (x, slope) = &ops.state;
            let (xs, gs) = (values(x), values(&grad));
            let mut dx = zeroed(xs.len());
            dx.par_chunks_mut(1 << 14)
                .zip(gs.par_chunks(1 << 14).zip(xs.par_chunks(1 << 14)))
                .for_each(|(o, (g, x))| {
                    for ((o, &g), &v) in o.iter_mut().zip(g).zip(x) {
                        *o = g * act_grad(v, *slope);
                    }
                });
            let shape = grad.layout().shape().clone();
            grads.register::<Flex>(parent.id, tensor(dx, shape));
        }
    }
}

/// `[1, 2, 1] / 4`: one axis of the blur.
const BLUR: [f32; 3] = [0.25, 0.5, 0.25];

/// Sizes of a blur-down: input planes `h × w`, output `ho × wo`, and for each padded index the
/// input index it reflects (`-1 → 1`, `len → len − 2`).
struct BlurGeom {
    planes: usize,
    h: usize,
    w: usize,
    ho: usize,
    wo: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
}

impl BlurGeom {
    fn new(shape: &[usize]) -> Self {
        let (h, w) = (shape[2], shape[3]);
        let src = |len: usize| -> Vec<usize> {
            (0..len + 2)
                .map(|i| match i {
                    0 => 1,
                    i if i == len + 1 => len - 2,
                    i => i - 1,
                })
                .collect()
        };
        BlurGeom {
            planes: shape[0] * shape[1],
            h,
            w,
            ho: (h - 1) / 2 + 1,
            wo: (w - 1) / 2 + 1,
            rows: src(h),
            cols: src(w),
        }
    }
}

fn blur_forward(x: &FlexTensor) -> FlexTensor {
    let shape: Vec<usize> = x.layout().shape().iter().copied().collect();
    let g = BlurGeom::new(&shape);
    let x = contiguous(x);
    let xs = values(&x);
    let mut y = zeroed(g.planes * g.ho * g.wo);
    y.par_chunks_mut(g.ho * g.wo)
        .zip(xs.par_chunks(g.h * g.w))
        .with_min_len(min_planes(g.h * g.w))
        .for_each(|(out, x)| {
            for i in 0..g.ho {
                let o = &mut out[i * g.wo..][..g.wo];
                for (a, fa) in BLUR.iter().enumerate() {
                    let row = &x[g.rows[2 * i + a] * g.w..][..g.w];
                    for (j, v) in o.iter_mut().enumerate() {
                        let c = &g.cols[2 * j..2 * j + 3];
                        *v +=
                            fa * (BLUR[0] * row[c[0]] + BLUR[1] * row[c[1]] + BLUR[2] * row[c[2]]);
                    }
                }
            }
        });
    tensor(y, vec![shape[0], shape[1], g.ho, g.wo])
}

/// The transpose of [`blur_forward`]: each output gradient spread over the 3×3 inputs it read.
fn blur_backward(shape: &[usize], grad: &FlexTensor) -> FlexTensor {
    let g = BlurGeom::new(shape);
    let grad = contiguous(grad);
    let gs = values(&grad);
    let mut gx = zeroed(g.planes * g.h * g.w);
    gx.par_chunks_mut(g.h * g.w)
        .zip(gs.par_chunks(g.ho * g.wo))
        .with_min_len(min_planes(g.h * g.w))
        .for_each(|(out, gy)| {
            for i in 0..g.ho {
                let gyr = &gy[i * g.wo..][..g.wo];
                for (a, fa) in BLUR.iter().enumerate() {
                    let row = &mut out[g.rows[2 * i + a] * g.w..][..g.w];
                    for (j, &v) in gyr.iter().enumerate() {
                        let c = &g.cols[2 * j..2 * j + 3];
                        let v = fa * v;
                        row[c[0]] += BLUR[0] * v;
                        row[c[1]] += BLUR[1] * v;
                        row[c[2]] += BLUR[2] * v;
                    }
                }
            }
        });
    tensor(gx, shape.to_vec())
}

#[derive(Debug)]
struct BlurGrad;

impl Backward<Flex, 1> for BlurGrad {
    /// The input's shape.
    type State = Vec<usize>;

    fn backward(self, ops: Ops<Vec<usize>, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [parent] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        if let Some(parent) = parent {
            grads.register::<Flex>(parent.id, blur_backward(&ops.state, &grad));
        }
    }
}

/// What the backward needs: the normalised input and each plane's `1 / sqrt(var + eps)`.
#[derive(Clone, Debug)]
struct Saved {
    xhat: FlexTensor,
    inv_std: Vec<f32>,
    slope: f32,
}

#[derive(Debug)]
struct NormActGrad;

impl Backward<Flex, 1> for NormActGrad {
    type State = Saved;

    fn backward(self, ops: Ops<Saved, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [parent] = ops.parents;
        let grad = grads.consume::<Flex>(&ops.node);
        if let Some(parent) = parent {
            grads.register::<Flex>(parent.id, backward(&ops.state, &grad));
        }
    }
}

impl<C: CheckpointStrategy> NormActBackend for Autodiff<Flex, C> {
    fn norm_act(x: FloatTensor<Self>, eps: f32, slope: f32) -> FloatTensor<Self> {
        match NormActGrad
            .prepare::<C>([x.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => {
                let (y, xhat, inv_std) = forward(x.primitive(), eps, slope);
                prep.finish(
                    Saved {
                        xhat,
                        inv_std,
                        slope,
                    },
                    y,
                )
            }
            OpsKind::UnTracked(prep) => prep.finish(forward_output(x.primitive(), eps, slope)),
        }
    }

    fn leaky_relu(x: FloatTensor<Self>, slope: f32) -> FloatTensor<Self> {
        let y = map_elems(x.primitive(), |v| act(v, slope));
        match ActGrad.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => prep.finish((contiguous(x.primitive()), slope), y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }

    fn upsample2x(x: FloatTensor<Self>) -> FloatTensor<Self> {
        // Reached untracked (see `upsample2x`); a tracked input takes Burn's interpolate, whose
        // backward Autodiff records.
        if !x.is_tracked() {
            return FloatTensor::<Self>::new(upsample_forward(x.primitive()));
        }
        let shape = x.primitive().layout().shape();
        let size = [2 * shape[2], 2 * shape[3]];
        let mut options = InterpolateOptions::new(InterpolateMode::Bilinear);
        options.align_corners = false;
        <Self as ModuleOps<Self>>::interpolate(x, size, options)
    }

    fn blur_down(x: FloatTensor<Self>) -> FloatTensor<Self> {
        let shape: Vec<usize> = x.primitive().layout().shape().iter().copied().collect();
        let y = blur_forward(x.primitive());
        match BlurGrad.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(prep) => prep.finish(shape, y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }
}

/// Planes of `t`: `[B, C, rest...]` → (B·C, elements per plane).
fn planes(t: &FlexTensor) -> (usize, usize) {
    let shape = t.layout().shape();
    let bc = shape.iter().take(2).product::<usize>();
    let n = shape.iter().skip(2).product::<usize>();
    (bc, n)
}

/// Planes per rayon task, so a task has at least ~16 k elements (small planes would otherwise
/// cost more in scheduling than in arithmetic).
fn min_planes(n: usize) -> usize {
    (16_384 / n.max(1)).max(1)
}

const LANES: usize = 16;

/// Sum of `f(a, b)` over pairs of `a` and `b` in 16 lanes: vectorisable, and more accurate than
/// one running sum.
#[inline(always)]
fn lane_sum2(a: &[f32], b: &[f32], f: impl Fn(f32, f32) -> f32) -> f32 {
    let mut acc = [0f32; LANES];
    let (ac, bc) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f32 = ac
        .remainder()
        .iter()
        .zip(bc.remainder())
        .map(|(&x, &y)| f(x, y))
        .sum();
    for (ca, cb) in ac.zip(bc) {
        for j in 0..LANES {
            acc[j] += f(ca[j], cb[j]);
        }
    }
    acc.iter().sum::<f32>() + tail
}

/// `v` for `v > 0`, `slope · v` otherwise. Branch-free: a branch on the sign of normalised
/// activations is mispredicted half the time (measured 8 ns per element against 0.5).
#[inline(always)]
fn act(v: f32, slope: f32) -> f32 {
    v.max(0.0) + slope * v.min(0.0)
}

/// The derivative of [`act`] at `v` (1 or `slope`), branch-free as [`act`].
#[inline(always)]
fn act_grad(v: f32, slope: f32) -> f32 {
    let pos = f32::from(u8::from(v > 0.0));
    pos + (1.0 - pos) * slope
}

/// Mean and inverse standard deviation (biased variance, `eps` added) of one plane.
fn plane_stats(x: &[f32], eps: f32) -> (f32, f32) {
    let len = x.len() as f32;
    let mean = lane_sum2(x, x, |v, _| v) / len;
    let var = lane_sum2(x, x, |v, _| (v - mean) * (v - mean)) / len;
    (mean, 1.0 / (var + eps).sqrt())
}

/// Output, normalised input, and per-plane inverse standard deviations.
fn forward(x: &FlexTensor, eps: f32, slope: f32) -> (FlexTensor, FlexTensor, Vec<f32>) {
    let shape = x.layout().shape().clone();
    let x = contiguous(x);
    let (bc, n) = planes(&x);
    let xs = values(&x);
    let mut xhat = zeroed(bc * n);
    let mut inv_std = vec![0f32; bc];
    xhat.par_chunks_mut(n.max(1))
        .zip(xs.par_chunks(n.max(1)))
        .zip(inv_std.par_iter_mut())
        .with_min_len(min_planes(n))
        .for_each(|((out, x), s)| {
            let (mean, inv_std) = plane_stats(x, eps);
            *s = inv_std;
            for (o, &v) in out.iter_mut().zip(x) {
                *o = (v - mean) * inv_std;
            }
        });
    let xhat = tensor(xhat, shape);
    if slope == 1.0 {
        return (xhat.clone(), xhat, inv_std);
    }
    (map_elems(&xhat, |v| act(v, slope)), xhat, inv_std)
}

/// The output of [`forward`] alone, in one buffer (no normalised copy kept for a backward):
/// statistics, then `act((v − mean)·s)` in the same pass.
fn forward_output(x: &FlexTensor, eps: f32, slope: f32) -> FlexTensor {
    let shape = x.layout().shape().clone();
    let x = contiguous(x);
    let (bc, n) = planes(&x);
    let xs = values(&x);
    let mut y = zeroed(bc * n);
    y.par_chunks_mut(n.max(1))
        .zip(xs.par_chunks(n.max(1)))
        .with_min_len(min_planes(n))
        .for_each(|(out, x)| {
            let (mean, s) = plane_stats(x, eps);
            for (o, &v) in out.iter_mut().zip(x) {
                *o = act((v - mean) * s, slope);
            }
        });
    tensor(y, shape)
}

/// The input gradient: with `g' = g · act'(x̂)`, `dx = s · (g' − mean(g') − x̂ · mean(g' · x̂))`
/// per plane.
fn backward(saved: &Saved, grad: &FlexTensor) -> FlexTensor {
    let shape = saved.xhat.layout().shape().clone();
    let grad = contiguous(grad);
    let (bc, n) = planes(&saved.xhat);
    let gs = values(&grad);
    let xh = values(&saved.xhat);
    let slope = saved.slope;
    let d = |v: f32| act_grad(v, slope);
    let mut dx = zeroed(bc * n);
    dx.par_chunks_mut(n.max(1))
        .zip(gs.par_chunks(n.max(1)))
        .zip(xh.par_chunks(n.max(1)))
        .zip(saved.inv_std.par_iter())
        .with_min_len(min_planes(n))
        .for_each(|(((out, g), xh), &s)| {
            let len = g.len() as f32;
            let m1 = lane_sum2(g, xh, |g, v| g * d(v)) / len;
            let m2 = lane_sum2(g, xh, |g, v| g * d(v) * v) / len;
            for ((o, &g), &v) in out.iter_mut().zip(g).zip(xh) {
                *o = s * (g * d(v) - m1 - v * m2);
            }
        });
    tensor(dx, shape)
}
