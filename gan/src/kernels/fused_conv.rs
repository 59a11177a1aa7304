//! Training convs as differentiable ops with hand-written backwards on Flex: the row split
//! ([`super::conv2d_rows`]'s math, zero or reflect padding) and im2col.
//!
//! Why: composed of Burn ops, the row split pads, slices and stacks the input (three copies),
//! sums `k` row blocks with `k − 1` allocating adds, and its backward turns every slice into a
//! zero tensor of the sliced one's size plus a slice-assign: for a 3×3 conv, three zero-filled
//! copies of the matmul's output and three of the padded input. Here the forward gathers the
//! padded, width-shifted rows once (reading a reflect padding in place), multiplies once and
//! sums the row blocks in one pass; the backward scatters the output gradient once, multiplies
//! twice and gathers the input gradient in one pass, all on rayon. The column matrix is laid
//! out channel-major, `[Ci·k, B·Hp·Wo]`, so one 2-D matmul covers the batch both ways without a
//! transpose copy. im2col is the same with `[Ci·k², B·Ho·Wo]` columns, for convs with one or a
//! few input channels. The matmuls call `gemm` directly (see [`super::gemm`]).
use burn::backend::autodiff::Autodiff;
use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{Backend, Dispatch, Flex, backend_extension};
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;
use std::sync::Arc;

use super::flex::{contiguous, on_flex_f32, reflect_index, tensor, values, zeroed};
use super::fused;
use super::gemm::matmul;

#[backend_extension(Flex, Autodiff)]
pub trait ConvRowsBackend: Backend {
    /// A stride-1 2-D conv of `x` `[B, Ci, H, W]` padded by `pad` on all sides (reflected when
    /// `reflect`, zeros otherwise): `weight` `[Co, Ci, k, k]`, `bias` `[Co]`. `im2col`: as one
    /// matmul over the `k²` shifted copies (zero padding only) instead of the row split.
    fn conv_rows(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        pad: usize,
        reflect: bool,
        im2col: bool,
    ) -> FloatTensor<Self>;

    /// An inference conv padded by `pad` (reflected when `reflect`): Winograd F(4×4, 3×3) when
    /// `winograd` (3×3, zero padding ≤ 1: [`super::winograd`]), the direct sum of shifted rows
    /// otherwise ([`super::direct_conv`]). For untracked tensors; a tracked call takes the row
    /// split instead, which has a backward.
    fn conv_inference(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        pad: usize,
        reflect: bool,
        winograd: bool,
    ) -> FloatTensor<Self>;
}

/// The fused row-split conv where it applies: a tracked f32 input or weight on Flex. `None`
/// otherwise, and the caller composes Burn's ops. `reflect`: the padding reflects the input
/// (`nets::reflect`) instead of adding zeros; it needs `pad` < H, W.
pub fn conv_rows(
    x: &Tensor<4>,
    weight: &Tensor<4>,
    bias: Option<&Tensor<1>>,
    pad: usize,
    reflect: bool,
) -> Option<Tensor<4>> {
    call(x, weight, bias, pad, reflect, false)
}

/// The fused im2col conv (zero padding `pad`), where it applies as [`conv_rows`]: for convs
/// with very few input channels, whose `Ci·k²` im2col columns are fewer than the row split's
/// `Co·k` product rows.
pub fn conv_im2col(
    x: &Tensor<4>,
    weight: &Tensor<4>,
    bias: Option<&Tensor<1>>,
    pad: usize,
) -> Option<Tensor<4>> {
    call(x, weight, bias, pad, false, true)
}

fn call(
    x: &Tensor<4>,
    weight: &Tensor<4>,
    bias: Option<&Tensor<1>>,
    pad: usize,
    reflect: bool,
    im2col: bool,
) -> Option<Tensor<4>> {
    let tracked = x.is_tracked() || weight.is_tracked();
    let [_, ci, h, w] = x.dims();
    let [co, wci, k, k2] = weight.dims();
    if !tracked || !on_flex_f32(x) || !on_flex_f32(weight) || !fused("conv") {
        return None;
    }
    // Shapes the kernels do not cover go to Burn's ops (and its error messages).
    let bias_fits = bias.is_none_or(|b| b.dims()[0] == co);
    let fits = wci == ci && k == k2 && k > 0 && h + 2 * pad >= k && w + 2 * pad >= k && bias_fits;
    if !fits || (reflect && (pad >= h || pad >= w)) {
        return None;
    }
    let bias = match bias {
        Some(b) => b.clone(),
        None => Tensor::zeros([co], &weight.device()),
    };
    Some(Tensor::from_dispatch(
        <Dispatch as ConvRowsBackend>::conv_rows(
            x.clone().into_dispatch(),
            weight.clone().into_dispatch(),
            bias.into_dispatch(),
            pad,
            reflect,
            im2col,
        ),
    ))
}

/// [`ConvRowsBackend::conv_inference`] on Flex tensors.
fn inference_forward(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    pad: usize,
    reflect: bool,
    winograd: bool,
) -> FlexTensor {
    if winograd {
        super::winograd::forward(x, weight, bias, pad)
    } else {
        super::direct_conv::forward(x, weight, bias, pad, reflect)
    }
}

/// The conv of `c` on `x` through [`ConvRowsBackend::conv_inference`], when `x`, the weight and
/// the bias are untracked f32 tensors on Flex; `None` otherwise. The caller has checked that
/// the shapes suit the chosen kernel.
pub(crate) fn inference_conv(
    c: &Conv2d,
    x: &Tensor<4>,
    pad: usize,
    reflect: bool,
    winograd: bool,
) -> Option<Tensor<4>> {
    let w = c.weight.val();
    let bias = c.bias.as_ref().map(|b| b.val());
    let tracked = x.is_tracked() || w.is_tracked() || bias.as_ref().is_some_and(|b| b.is_tracked());
    if tracked || !on_flex_f32(x) || !on_flex_f32(&w) {
        return None;
    }
    let co = w.dims()[0];
    let bias = bias.unwrap_or_else(|| Tensor::zeros([co], &w.device()));
    Some(Tensor::from_dispatch(
        <Dispatch as ConvRowsBackend>::conv_inference(
            x.clone().into_dispatch(),
            w.into_dispatch(),
            bias.into_dispatch(),
            pad,
            reflect,
            winograd,
        ),
    ))
}

/// Sizes of one conv: input `[b, ci, h, w]`, kernel `k`, padded `hp × wp`, output `ho × wo`.
#[derive(Clone, Copy, Debug)]
struct Geom {
    b: usize,
    ci: usize,
    co: usize,
    k: usize,
    h: usize,
    w: usize,
    pad: usize,
    reflect: bool,
    im2col: bool,
    hp: usize,
    ho: usize,
    wo: usize,
}

impl Geom {
    fn new(x: &FlexTensor, weight: &FlexTensor, pad: usize, reflect: bool, im2col: bool) -> Self {
        let xs = x.layout().shape();
        let ws = weight.layout().shape();
        let (b, ci, h, w) = (xs[0], xs[1], xs[2], xs[3]);
        let (co, k) = (ws[0], ws[2]);
        let (hp, wp) = (h + 2 * pad, w + 2 * pad);
        Geom {
            b,
            ci,
            co,
            k,
            h,
            w,
            pad,
            reflect,
            im2col,
            hp,
            ho: hp + 1 - k,
            wo: wp + 1 - k,
        }
    }

    /// Columns per image in the column matrix: all padded rows × the output width for the row
    /// split, the output pixels for im2col.
    fn n(&self) -> usize {
        if self.im2col {
            self.ho * self.wo
        } else {
            self.hp * self.wo
        }
    }

    /// Row blocks per output channel in the matmul's output: the `k` kernel rows of the row
    /// split, one for im2col.
    fn blocks(&self) -> usize {
        if self.im2col { 1 } else { self.k }
    }

    /// Rows of the column matrix and of the matmul's output.
    fn rows(&self) -> (usize, usize) {
        if self.im2col {
            (self.ci * self.k * self.k, self.co)
        } else {
            (self.ci * self.k, self.co * self.k)
        }
    }

    /// The input index that padded index `i` reads along an axis of length `len` (reflect
    /// mode: `-1 → 1`, `len → len − 2`).
    fn source(&self, i: usize, len: usize) -> usize {
        reflect_index(i as isize - self.pad as isize, len)
    }

    /// Output columns `c` whose input column `c + kx − pad` lies inside the image.
    fn valid_cols(&self, kx: usize) -> std::ops::Range<usize> {
        let lo = self.pad.saturating_sub(kx);
        let hi = (self.pad + self.w).saturating_sub(kx).min(self.wo);
        lo..hi.max(lo)
    }
}

/// What the backward needs: the column matrix, the weight as `[Co·k, Ci·k]`, the sizes.
#[derive(Clone, Debug)]
struct Saved {
    cols: Arc<Vec<f32>>,
    wm: Arc<Vec<f32>>,
    g: Geom,
}

/// `[Ci·k, B·Hp·Wo]`: row `ci·k + kx`, column `b·Hp·Wo + r·Wo + c` holds the padded input at
/// `(b, ci, r, c + kx)`.
fn gather_cols(x: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn) = (g.n(), g.b * g.n());
    let mut cols = zeroed(g.ci * g.k * bn);
    cols.par_chunks_mut(bn).enumerate().for_each(|(row, out)| {
        let (ci, kx) = (row / g.k, row % g.k);
        let plane = |b: usize| &x[(b * g.ci + ci) * g.h * g.w..][..g.h * g.w];
        if g.reflect {
            let wp = g.w + 2 * g.pad;
            let mut padded = vec![0f32; wp];
            for b in 0..g.b {
                for r in 0..g.hp {
                    let src = &plane(b)[g.source(r, g.h) * g.w..][..g.w];
                    for (j, p) in padded.iter_mut().enumerate() {
                        *p = src[g.source(j, g.w)];
                    }
                    out[b * n + r * g.wo..][..g.wo].copy_from_slice(&padded[kx..kx + g.wo]);
                }
            }
            return;
        }
        let valid = g.valid_cols(kx);
        let off = valid.start + kx - g.pad;
        for b in 0..g.b {
            for y in 0..g.h {
                let src = &plane(b)[y * g.w..][..g.w];
                let dst = &mut out[b * n + (y + g.pad) * g.wo..][..g.wo];
                dst[valid.clone()].copy_from_slice(&src[off..off + valid.len()]);
            }
        }
    });
    cols
}

/// The weight `[Co, Ci, k, k]` as `[Co·k, Ci·k]` (row `co·k + ky`, column `ci·k + kx`).
fn weight_rows(w: &[f32], g: Geom) -> Vec<f32> {
    permute_weight(w, g, true)
}

/// Index `(co, ci, ky, kx)` of the weight layout `[Co, Ci, k, k]` and of the row split's
/// `[Co·k, Ci·k]`; `to_rows` copies from the first into the second, otherwise back.
fn permute_weight(src: &[f32], g: Geom, to_rows: bool) -> Vec<f32> {
    let k = g.k;
    let mut dst = vec![0f32; g.co * g.ci * k * k];
    for co in 0..g.co {
        for ci in 0..g.ci {
            for ky in 0..k {
                for kx in 0..k {
                    let plain = ((co * g.ci + ci) * k + ky) * k + kx;
                    let rows = (co * k + ky) * g.ci * k + ci * k + kx;
                    let (d, s) = if to_rows {
                        (rows, plain)
                    } else {
                        (plain, rows)
                    };
                    dst[d] = src[s];
                }
            }
        }
    }
    dst
}

/// `[B, Co, Ho, Wo]` from `z = Wm · cols` (`[Co·k, B·Hp·Wo]`): the sum over `ky` of row
/// block `co·k + ky` shifted up by `ky`, plus the bias. For im2col (one block, `[Co, B·Ho·Wo]`)
/// that is `z` transposed to batch-major, plus the bias.
fn sum_rows(z: &[f32], bias: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn, plane, kb) = (g.n(), g.b * g.n(), g.ho * g.wo, g.blocks());
    let mut y = zeroed(g.b * g.co * plane);
    y.par_chunks_mut(plane).enumerate().for_each(|(p, out)| {
        let (b, co) = (p / g.co, p % g.co);
        out.fill(bias[co]);
        for ky in 0..kb {
            let src = &z[(co * kb + ky) * bn + b * n + ky * g.wo..][..plane];
            for (o, s) in out.iter_mut().zip(src) {
                *o += s;
            }
        }
    });
    y
}

/// The gradient of `z` from the output's, the transpose of [`sum_rows`]: row block
/// `co·k + ky` holds `gy[b, co]` shifted down by `ky`, zeros elsewhere.
fn scatter_rows(gy: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn, plane, kb) = (g.n(), g.b * g.n(), g.ho * g.wo, g.blocks());
    let mut gz = zeroed(g.co * kb * bn);
    gz.par_chunks_mut(bn).enumerate().for_each(|(row, out)| {
        let (co, ky) = (row / kb, row % kb);
        for b in 0..g.b {
            let src = &gy[(b * g.co + co) * plane..][..plane];
            out[b * n + ky * g.wo..][..plane].copy_from_slice(src);
        }
    });
    gz
}

/// The input gradient from the column matrix's: the transpose of [`gather_cols`], summing the
/// `k` shifted columns that read each input pixel (and, reflecting, the padded pixels that
/// copy it).
fn gather_input_grad(gcols: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn, plane) = (g.n(), g.b * g.n(), g.h * g.w);
    let mut gx = zeroed(g.b * g.ci * plane);
    gx.par_chunks_mut(plane).enumerate().for_each(|(p, out)| {
        let (b, ci) = (p / g.ci, p % g.ci);
        let row = |kx: usize| &gcols[(ci * g.k + kx) * bn + b * n..][..n];
        if g.reflect {
            // The padded plane's gradient, then folded back onto the pixels it copies.
            let wp = g.w + 2 * g.pad;
            let mut padded = vec![0f32; g.hp * wp];
            for kx in 0..g.k {
                let src = row(kx);
                for r in 0..g.hp {
                    let dst = &mut padded[r * wp + kx..][..g.wo];
                    for (d, s) in dst.iter_mut().zip(&src[r * g.wo..][..g.wo]) {
                        *d += s;
                    }
                }
            }
            for r in 0..g.hp {
                let dst = &mut out[g.source(r, g.h) * g.w..][..g.w];
                for (j, v) in padded[r * wp..][..wp].iter().enumerate() {
                    dst[g.source(j, g.w)] += v;
                }
            }
            return;
        }
        for kx in 0..g.k {
            let valid = g.valid_cols(kx);
            let off = valid.start + kx - g.pad;
            let src = row(kx);
            for y in 0..g.h {
                let s = &src[(y + g.pad) * g.wo..][valid.clone()];
                let dst = &mut out[y * g.w + off..][..valid.len()];
                for (d, s) in dst.iter_mut().zip(s) {
                    *d += s;
                }
            }
        }
    });
    gx
}

/// im2col's `[Ci·k², B·Ho·Wo]`: row `(ci·k + ky)·k + kx`, column `b·Ho·Wo + r·Wo + c` holds the
/// zero-padded input at `(b, ci, r + ky, c + kx)`.
fn gather_im2col(x: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn) = (g.n(), g.b * g.n());
    let mut cols = zeroed(g.ci * g.k * g.k * bn);
    cols.par_chunks_mut(bn).enumerate().for_each(|(row, out)| {
        let (ci, ky, kx) = (row / (g.k * g.k), row / g.k % g.k, row % g.k);
        let valid = g.valid_cols(kx);
        let off = valid.start + kx - g.pad;
        for b in 0..g.b {
            let plane = &x[(b * g.ci + ci) * g.h * g.w..][..g.h * g.w];
            for r in 0..g.ho {
                let Some(y) = (r + ky).checked_sub(g.pad).filter(|&y| y < g.h) else {
                    continue;
                };
                let src = &plane[y * g.w + off..][..valid.len()];
                out[b * n + r * g.wo..][valid.clone()].copy_from_slice(src);
            }
        }
    });
    cols
}

/// The transpose of [`gather_im2col`] for the input gradient.
fn im2col_input_grad(gcols: &[f32], g: Geom) -> Vec<f32> {
    let (n, bn, plane) = (g.n(), g.b * g.n(), g.h * g.w);
    let mut gx = zeroed(g.b * g.ci * plane);
    gx.par_chunks_mut(plane).enumerate().for_each(|(p, out)| {
        let (b, ci) = (p / g.ci, p % g.ci);
        for ky in 0..g.k {
            for kx in 0..g.k {
                let valid = g.valid_cols(kx);
                let off = valid.start + kx - g.pad;
                let src = &gcols[((ci * g.k + ky) * g.k + kx) * bn + b * n..][..n];
                for r in 0..g.ho {
                    let Some(y) = (r + ky).checked_sub(g.pad).filter(|&y| y < g.h) else {
                        continue;
                    };
                    let s = &src[r * g.wo..][valid.clone()];
                    for (d, s) in out[y * g.w + off..][..valid.len()].iter_mut().zip(s) {
                        *d += s;
                    }
                }
            }
        }
    });
    gx
}

/// The weight gradient `[Co, Ci, k, k]` from `gWm` (`[Co·k, Ci·k]`).
fn weight_grad(gwm: &[f32], g: Geom) -> Vec<f32> {
    permute_weight(gwm, g, false)
}

fn forward(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    pad: usize,
    reflect: bool,
    im2col: bool,
) -> (FlexTensor, Saved) {
    let g = Geom::new(x, weight, pad, reflect, im2col);
    let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
    let ((rows_in, rows_out), bn) = (g.rows(), g.b * g.n());
    let (cols, wm) = if im2col {
        (gather_im2col(values(&x), g), values(&weight).to_vec())
    } else {
        (gather_cols(values(&x), g), weight_rows(values(&weight), g))
    };
    let z = matmul((rows_out, bn, rows_in), &wm, (rows_in, 1), &cols, (bn, 1));
    let y = sum_rows(&z, values(&bias), g);
    let saved = Saved {
        cols: Arc::new(cols),
        wm: Arc::new(wm),
        g,
    };
    (tensor(y, vec![g.b, g.co, g.ho, g.wo]), saved)
}

impl ConvRowsBackend for Flex {
    fn conv_rows(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        pad: usize,
        reflect: bool,
        im2col: bool,
    ) -> FlexTensor {
        forward(&x, &weight, &bias, pad, reflect, im2col).0
    }

    fn conv_inference(
        x: FlexTensor,
        weight: FlexTensor,
        bias: FlexTensor,
        pad: usize,
        reflect: bool,
        winograd: bool,
    ) -> FlexTensor {
        inference_forward(&x, &weight, &bias, pad, reflect, winograd)
    }
}

#[derive(Debug)]
struct ConvRowsGrad;

impl Backward<Flex, 3> for ConvRowsGrad {
    type State = Saved;

    fn backward(self, ops: Ops<Saved, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [px, pw, pb] = ops.parents;
        let gy = contiguous(&grads.consume::<Flex>(&ops.node));
        let Saved { cols, wm, g } = ops.state;
        let gys = values(&gy);
        if let Some(pb) = pb {
            let plane = g.ho * g.wo;
            let gb: Vec<f32> = (0..g.co)
                .map(|co| {
                    (0..g.b)
                        .map(|b| gys[(b * g.co + co) * plane..][..plane].iter().sum::<f32>())
                        .sum()
                })
                .collect();
            grads.register::<Flex>(pb.id, tensor(gb, vec![g.co]));
        }
        if px.is_none() && pw.is_none() {
            return;
        }
        let ((rows_in, rows_out), bn) = (g.rows(), g.b * g.n());
        let gz = scatter_rows(gys, g);
        if let Some(pw) = pw {
            // gWm = gz · colsᵀ (im2col: already the weight's layout)
            let gwm = matmul((rows_out, rows_in, bn), &gz, (bn, 1), &cols, (1, bn));
            let gw = if g.im2col { gwm } else { weight_grad(&gwm, g) };
            grads.register::<Flex>(pw.id, tensor(gw, vec![g.co, g.ci, g.k, g.k]));
        }
        if let Some(px) = px {
            // gcols = Wmᵀ · gz
            let gcols = matmul((rows_in, bn, rows_out), &wm, (1, rows_in), &gz, (bn, 1));
            let gx = if g.im2col {
                im2col_input_grad(&gcols, g)
            } else {
                gather_input_grad(&gcols, g)
            };
            grads.register::<Flex>(px.id, tensor(gx, vec![g.b, g.ci, g.h, g.w]));
        }
    }
}

impl<C: CheckpointStrategy> ConvRowsBackend for Autodiff<Flex, C> {
    fn conv_rows(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        pad: usize,
        reflect: bool,
        im2col: bool,
    ) -> FloatTensor<Self> {
        let prep = ConvRowsGrad
            .prepare::<C>([x.node(), weight.node(), bias.node()])
            .compute_bound()
            .stateful();
        let (y, saved) = forward(
            x.primitive(),
            weight.primitive(),
            bias.primitive(),
            pad,
            reflect,
            im2col,
        );
        match prep {
            OpsKind::Tracked(prep) => prep.finish(saved, y),
            OpsKind::UnTracked(prep) => prep.finish(y),
        }
    }

    fn conv_inference(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
        pad: usize,
        reflect: bool,
        winograd: bool,
    ) -> FloatTensor<Self> {
        if x.is_tracked() || weight.is_tracked() || bias.is_tracked() {
            return Self::conv_rows(x, weight, bias, pad, reflect, false);
        }
        let (x, w, b) = (x.primitive(), weight.primitive(), bias.primitive());
        FloatTensor::<Self>::new(inference_forward(x, w, b, pad, reflect, winograd))
    }
}
