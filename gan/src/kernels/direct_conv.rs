//! Stride-1 convs with few filters at inference (G's 7×7 stem, 1 → ngf, and head, ngf → 1) as a
//! direct sum of shifted rows on Flex.
//!
//! Why: Flex's conv took 120 ms for the ngf-64 generator's stem at 256² and about as long for
//! its head (205 M multiply-adds each), nearly a tenth of the pass on one thread. With one
//! input or one output channel there is no matrix product to hand to gemm, and im2col would
//! copy the input 49 times. Here each output row is `bias + Σ w · (input row shifted by kx)` over the
//! input channels and kernel rows: each term one vectorised multiply-add over a row that stays
//! in L1. Output rows are the parallel tasks, so a single output plane (the head) still uses
//! both cores. The padding (zeros or reflection) is copied once into a padded input.
//!
//! Only for untracked f32 tensors on Flex; training keeps the fused convs of
//! [`super::fused_conv`], which have a backward. `GANSLAM_BURN_OPS=direct` (or `infer`) switches
//! it off.
use burn::backend::flex::FlexTensor;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;

use super::flex::reflect_index;
use super::flex::{contiguous, tensor, values, zeroed};
use super::fused_conv::inference_conv;
use super::inference_fast;
use super::plain_pad;

/// Most `Ci·Co` filters for which the direct sum beats Flex's conv (the stem and head of the
/// ngf-64 generator have 64).
pub const MAX_FILTERS: usize = 256;

/// `c.forward(x)` as the direct sum where it applies: a stride-1, dilation-1, ungrouped conv
/// with symmetric zero padding and at most [`MAX_FILTERS`] filters, on untracked f32 Flex
/// tensors. `None` otherwise.
pub fn conv(c: &Conv2d, x: &Tensor<4>) -> Option<Tensor<4>> {
    call(c, x, plain_pad(c)?, false)
}

/// `c.forward(reflect(x, p))` (`nets::reflect`) as the direct sum, for a conv without padding
/// of its own; `None` where [`conv`] would not apply, or `p` ≥ H, W.
pub fn conv_reflect(c: &Conv2d, x: &Tensor<4>, p: usize) -> Option<Tensor<4>> {
    let [_, _, h, w] = x.dims();
    if plain_pad(c) != Some(0) || p >= h || p >= w {
        return None;
    }
    call(c, x, p, true)
}

/// The direct sum for a plain conv (see [`plain_pad`]) padded by `pad`, where it fits.
fn call(c: &Conv2d, x: &Tensor<4>, pad: usize, reflect: bool) -> Option<Tensor<4>> {
    let [co, ci, kh, kw] = c.weight.dims();
    let [_, xc, h, wd] = x.dims();
    let fits = kh == kw && kh > 0 && ci == xc && h + 2 * pad >= kh && wd + 2 * pad >= kw;
    if !fits || ci * co > MAX_FILTERS || !inference_fast("direct") {
        return None;
    }
    inference_conv(c, x, pad, reflect, false)
}

/// The conv of `x` `[B, Ci, H, W]` with `weight` `[Co, Ci, k, k]` and `bias` `[Co]`, padded by
/// `pad` (reflected when `reflect`, zeros otherwise), as `Conv2d::forward` computes it.
pub(crate) fn forward(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    pad: usize,
    reflect: bool,
) -> FlexTensor {
    let xs = x.layout().shape();
    let ws = weight.layout().shape();
    let (b, ci, h, w) = (xs[0], xs[1], xs[2], xs[3]);
    let (co, k) = (ws[0], ws[2]);
    let (hp, wp) = (h + 2 * pad, w + 2 * pad);
    let (ho, wo) = (hp + 1 - k, wp + 1 - k);
    let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
    let (x, weight, bias) = (values(&x), values(&weight), values(&bias));
    // Padded index → input index, or none (a zero).
    let source = |i: usize, len: usize| -> Option<usize> {
        let i = i as isize - pad as isize;
        if reflect {
            Some(reflect_index(i, len))
        } else {
            (i >= 0 && i < len as isize).then_some(i as usize)
        }
    };
    let mut padded = zeroed(b * ci * hp * wp);
    padded
        .par_chunks_mut(hp * wp)
        .zip(x.par_chunks(h * w))
        .for_each(|(dst, plane)| {
            for (r, row) in dst.chunks_exact_mut(wp).enumerate() {
                let Some(sr) = source(r, h) else { continue };
                let src = &plane[sr * w..][..w];
                row[pad..][..w].copy_from_slice(src);
                for c in (0..pad).chain(pad + w..wp) {
                    if let Some(sc) = source(c, w) {
                        row[c] = src[sc];
                    }
                }
            }
        });
    let mut y = zeroed(b * co * ho * wo);
    y.par_chunks_mut(wo).enumerate().for_each(|(idx, acc)| {
        let (plane, oy) = (idx / ho, idx % ho);
        let (bi, o) = (plane / co, plane % co);
        acc.fill(bias[o]);
        for i in 0..ci {
            let input = &padded[(bi * ci + i) * hp * wp..][..hp * wp];
            let filter = &weight[(o * ci + i) * k * k..][..k * k];
            for ky in 0..k {
                let row = &input[(oy + ky) * wp..][..wp];
                for (kx, &wv) in filter[ky * k..][..k].iter().enumerate() {
                    for (a, &v) in acc.iter_mut().zip(&row[kx..kx + wo]) {
                        *a += wv * v;
                    }
                }
            }
        }
    });
    tensor(y, vec![b, co, ho, wo])
}
