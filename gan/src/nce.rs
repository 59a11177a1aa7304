//! PatchSampleF (the MLP head F), the PatchNCE loss and QS-Attn's global query selection
//! (`cut_qsattn.md` §2.1, §2.2, §4.3).
use burn::module::{Module, Param};
use burn::nn::{Initializer, Linear, LinearConfig};
use burn::tensor::activation::{log_softmax, relu, softmax};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use crate::config::InitType;
use crate::nets::initializer;

#[derive(Module, Debug)]
pub struct Mlp {
    l1: Linear,
    l2: Linear,
}

fn linear(din: usize, dout: usize, init: &Initializer, dev: &Device) -> Linear {
    let mut l = LinearConfig::new(din, dout)
        .with_initializer(init.clone())
        .init(dev);
    l.bias = Some(Param::from_tensor(Tensor::zeros([dout], dev)));
    l
}

impl Mlp {
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.l2.forward(relu(self.l1.forward(x)))
    }
}

/// CUT's `PatchSampleF` (`mlp_sample`): one `Linear(C_l, nc) → ReLU → Linear(nc, nc)` per NCE
/// layer, built eagerly from the known tap channels.
#[derive(Module, Debug)]
pub struct PatchSampleF {
    mlps: Vec<Mlp>,
}

/// Where the anchors of one layer come from.
#[derive(Clone, Debug)]
pub enum Anchors {
    /// Flat spatial positions (shared by every image of the batch, as CUT).
    Patches(Tensor<1, Int>),
    /// QS-Attn: the source's selected attention rows `[B, n, H·W]`.
    Attention(Tensor<3>),
}

impl PatchSampleF {
    pub fn new(channels: &[usize], nc: usize, init: InitType, gain: f64, dev: &Device) -> Self {
        let i = initializer(init, gain);
        PatchSampleF {
            mlps: channels
                .iter()
                .map(|&c| Mlp {
                    l1: linear(c, nc, &i, dev),
                    l2: linear(nc, nc, &i, dev),
                })
                .collect(),
        }
    }

    /// Sample layer `l`'s features at `anchors`, project them and L2-normalise: `[B·P, nc]`.
    pub fn forward(&self, l: usize, feat: Tensor<4>, anchors: &Anchors) -> Tensor<2> {
        let [b, c, h, w] = feat.dims();
        let flat = feat.reshape([b, c, h * w]).swap_dims(1, 2); // [B, HW, C]
        let picked = match anchors {
            Anchors::Patches(ids) => flat.select(1, ids.clone()),
            Anchors::Attention(a) => a.clone().matmul(flat),
        };
        let [_, p, _] = picked.dims();
        l2_normalize(self.mlps[l].forward(picked.reshape([b * p, c])))
    }
}

/// `x / (‖x‖₂ + 1e-7)` per row, as CUT's `Normalize`.
pub fn l2_normalize(x: Tensor<2>) -> Tensor<2> {
    let n = x
        .clone()
        .powf_scalar(2.0)
        .sum_dim(1)
        .sqrt()
        .add_scalar(1e-7);
    x / n
}

/// The first `min(n, positions)` entries of a seeded random permutation of `0..positions`.
pub fn sample_patch_ids(positions: usize, n: usize, rng: &mut impl Rng) -> Vec<i64> {
    let mut ids: Vec<i64> = (0..positions as i64).collect();
    ids.shuffle(rng);
    ids.truncate(n.min(positions));
    ids
}

/// PatchNCE (`patchnce.py`): `q` from the generated image, `k` from the source, both `[B·P, D]`
/// and normalised; negatives are the other anchors of the same image, the same-position entry of
/// the negative matrix is set to −10 as CUT does. Returns the mean over the B·P anchors.
pub fn patch_nce_loss(q: Tensor<2>, k: Tensor<2>, batch: usize, tau: f64) -> Tensor<1> {
    let k = k.detach();
    let [bp, d] = q.dims();
    let p = bp / batch.max(1);
    let dev = q.device();
    let l_pos = (q.clone() * k.clone()).sum_dim(1); // [BP, 1]
    let qb = q.reshape([batch, p, d]);
    let kb = k.reshape([batch, p, d]);
    let l_neg = qb.matmul(kb.swap_dims(1, 2)); // [B, P, P]
    let mut eye = vec![0.0f32; p * p];
    for i in 0..p {
        eye[i * p + i] = 1.0;
    }
    let eye = Tensor::<3>::from_data(TensorData::new(eye, [1, p, p]), &dev);
    let l_neg = l_neg * (eye.clone().neg().add_scalar(1.0)) - eye.mul_scalar(10.0);
    let logits = Tensor::cat(vec![l_pos, l_neg.reshape([bp, p])], 1).div_scalar(tau);
    let logp = log_softmax(logits, 1);
    logp.narrow(1, 0, 1).neg().mean()
}

/// Per-row entropy of `softmax(scores)` for `scores: [B, N, N]`, computed stably as
/// `logsumexp(z) − Σ softmax(z)·z`. Returns `[B, N]` on the host.
///
/// Computed on the host in f64 from the score values, rows in parallel: no gradient is needed, and one pass per
/// row replaces the five full-matrix tensor ops (max, exp, sum, log, softmax) it took on Flex.
pub fn row_entropies(scores: Tensor<3>) -> Vec<Vec<f32>> {
    let [b, n, m] = scores.dims();
    let v: Vec<f32> = scores
        .detach()
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap_or_default();
    let row_entropy = |z: &[f32]| -> f32 {
        let mx = z.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
        let (mut sum, mut dot) = (0.0f64, 0.0f64);
        for &zi in z {
            let e = (zi as f64 - mx).exp();
            sum += e;
            dot += e * zi as f64;
        }
        (mx + sum.ln() - dot / sum) as f32
    };
    // Rows in parallel (each row's sums stay sequential, so the values do not depend on the
    // thread count).
    (0..b)
        .map(|i| {
            (0..n)
                .into_par_iter()
                .map(|r| {
                    let o = (i * n + r) * m;
                    v.get(o..o + m).map_or(f32::NAN, row_entropy)
                })
                .collect()
        })
        .collect()
}

/// Indices of the `n` lowest entropies, ascending (stable: ties keep position order).
pub fn lowest_entropy_rows(entropies: &[f32], n: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..entropies.len()).collect();
    idx.sort_by(|&a, &b| entropies[a].total_cmp(&entropies[b]));
    idx.truncate(n.min(entropies.len()));
    idx
}

/// QS-Attn global selection from a score matrix `S = X·Xᵀ` `[B, N, N]`: softmax rows, keep the
/// `n` lowest-entropy rows per image. Returns `A_qs [B, n, N]` (on the graph) and the indices.
pub fn qs_select(scores: Tensor<3>, n: usize) -> (Tensor<3>, Vec<Vec<usize>>) {
    let ent = row_entropies(scores.clone());
    let a = softmax(scores, 2);
    let dev = a.device();
    let picks: Vec<Vec<usize>> = ent.iter().map(|e| lowest_entropy_rows(e, n)).collect();
    let rows: Vec<Tensor<3>> = picks
        .iter()
        .enumerate()
        .map(|(b, p)| {
            let ids: Vec<i64> = p.iter().map(|&i| i as i64).collect();
            let ids = Tensor::<1, Int>::from_data(TensorData::new(ids, [p.len()]), &dev);
            a.clone().narrow(0, b, 1).select(1, ids)
        })
        .collect();
    (Tensor::cat(rows, 0), picks)
}

/// QS-Attn global attention of raw source features `[B, C, H, W]`: `S = X·Xᵀ` (no scaling), then
/// the `n` lowest-entropy rows of `softmax(S)`, as [`qs_select`].
///
/// Same values as `qs_select(S, n).0` (test `qs_attention_matches_qs_select`), but only the
/// selected rows are built on the autodiff graph: softmax is row-wise, so softmax-then-select
/// equals select-then-softmax, and `S`'s picked rows are `X_picked·Xᵀ`. The entropies need every
/// row but no gradient, so the full `S` is computed detached. At 256² (N = 4096, n = 256) this
/// keeps a 16× smaller matrix, and its softmax backward, on the graph.
pub fn qs_attention(feat: Tensor<4>, n: usize) -> Tensor<3> {
    let [b, c, h, w] = feat.dims();
    let x = feat.reshape([b, c, h * w]).swap_dims(1, 2); // [B, N, C]
    let xd = x.clone().detach();
    let ent = row_entropies(xd.clone().matmul(xd.swap_dims(1, 2)));
    let dev = x.device();
    let rows: Vec<Tensor<3>> = ent
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let picks = lowest_entropy_rows(e, n);
            let ids: Vec<i64> = picks.iter().map(|&r| r as i64).collect();
            let ids = Tensor::<1, Int>::from_data(TensorData::new(ids, [picks.len()]), &dev);
            let xb = x.clone().narrow(0, i, 1); // [1, N, C]
            let q = xb.clone().select(1, ids); // [1, n, C]
            softmax(q.matmul(xb.swap_dims(1, 2)), 2) // [1, n, N]
        })
        .collect();
    Tensor::cat(rows, 0)
}
