//! Stride-1 3×3 convs at inference as Winograd's F(4×4, 3×3) on Flex.
//!
//! Why: every conv of CUT's generator but the two 7×7 heads is a stride-1 3×3 conv (99 % of the
//! ngf-64 net's 63 G multiply-adds at 256²), and a direct or im2col conv spends 144 multiplies
//! per 4×4 output block and channel pair. Winograd's minimal filtering (Lavin & Gray, "Fast
//! Algorithms for Convolutional Neural Networks", 2016) spends 36: each 6×6 input tile and each
//! filter is transformed once (`Bᵀ d B`, `G g Gᵀ`), the channel sums become 36 independent
//! matrix products `U[ξ] (Co×Ci) · V[ξ] (Ci×tiles)`, and `Aᵀ m A` maps each 6×6 product back
//! to a 4×4 output block. The transforms are linear passes over the activations and the
//! products plain gemms; rayon tasks take a few block rows each through all three steps (see
//! [`forward`]).
//!
//! Only for untracked f32 tensors on Flex (inference, evaluation): training keeps the fused row
//! split of [`super::fused_conv`], whose backward this does not have. Float rounding differs
//! from a direct conv (the transforms scale values by up to 8 and back), about 1e-6 of the
//! output's magnitude per layer here (tests in `tests/fast_paths.rs`); outputs of the cleaner
//! are rounded to three classes afterwards. `GANSLAM_BURN_OPS=winograd` (or `infer`, or
//! [`super::set_inference_fast_paths`]) switches it off.
use burn::backend::flex::FlexTensor;
use burn::nn::conv::Conv2d;
use burn::tensor::Tensor;
use rayon::prelude::*;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use super::flex::{contiguous, tensor, values, zeroed};
use super::fused_conv::inference_conv;
use super::gemm::gemm_raw;
use super::inference_fast;
use super::plain_pad;

/// Positions of the 6×6 transformed tile.
const XI: usize = 36;

/// `c.forward(x)` as Winograd F(4×4, 3×3) where it applies: a stride-1, dilation-1, ungrouped
/// 3×3 conv with symmetric zero padding ≤ 1 on untracked f32 Flex tensors, and at least
/// [`MIN_CHANNELS`] input and output channels. `None` otherwise (the caller runs the conv).
pub fn conv(c: &Conv2d, x: &Tensor<4>) -> Option<Tensor<4>> {
    let pad = plain_pad(c).filter(|&p| p <= 1)?;
    let [co, ci, kh, kw] = c.weight.dims();
    let [_, xc, h, wd] = x.dims();
    let fits = kh == 3 && kw == 3 && ci == xc && h + 2 * pad >= 3 && wd + 2 * pad >= 3;
    let small = ci < MIN_CHANNELS || co < MIN_CHANNELS;
    if !fits || small || !inference_fast("winograd") {
        return None;
    }
    inference_conv(c, x, pad, false, true)
}

/// Fewest input or output channels for the Winograd path. Not tuned: the narrowest convs
/// measured (the `cpu-small` net's 16-channel layers) gain; with fewer channels the transforms'
/// per-tile cost approaches the multiplies they save.
pub const MIN_CHANNELS: usize = 8;

/// Sizes of one conv: input `[b, ci, h, w]`, output `[b, co, ho, wo]`, `th × tw` output blocks
/// per image, grouped `rows` block rows at a time into `tasks` tasks per image.
#[derive(Clone, Copy, Debug)]
struct Geom {
    b: usize,
    ci: usize,
    co: usize,
    h: usize,
    w: usize,
    pad: usize,
    ho: usize,
    wo: usize,
    th: usize,
    tw: usize,
    /// Block rows per task and the tasks' count per image.
    rows: usize,
    tasks: usize,
}

impl Geom {
    /// Blocks one task transforms and multiplies (some may lie below the last block row).
    fn nt(&self) -> usize {
        self.rows * self.tw
    }
}

/// Output blocks transformed together, one per SIMD lane: every transform step is then one
/// vector operation over `LANES` neighbouring blocks of a block row.
const LANES: usize = 16;

/// Fewest output blocks one task handles: enough columns for the 36 products to run near the
/// gemm's speed, few enough that a task's transformed tiles stay in the core's cache.
const TASK_BLOCKS: usize = 64;

/// The conv of `x` `[B, Ci, H, W]` with `weight` `[Co, Ci, 3, 3]`, `bias` `[Co]` and zero
/// padding `pad` (≤ 1), as `Conv2d::forward` computes it (cross-correlation).
///
/// The work is split by block rows: each task transforms the input tiles of its `rows` block
/// rows in every channel, runs the 36 products on them and transforms the products back, all
/// in buffers of its own, so the transformed data (2.25× the activations) never leaves the
/// cache; only the 4-row output strips are written out and then copied into place.
pub(crate) fn forward(
    x: &FlexTensor,
    weight: &FlexTensor,
    bias: &FlexTensor,
    pad: usize,
) -> FlexTensor {
    let xs = x.layout().shape();
    let co = weight.layout().shape()[0];
    let (b, ci, h, w) = (xs[0], xs[1], xs[2], xs[3]);
    let (ho, wo) = (h + 2 * pad - 2, w + 2 * pad - 2);
    let (th, tw) = (ho.div_ceil(4), wo.div_ceil(4));
    let rows = TASK_BLOCKS.div_ceil(tw).min(th);
    let g = Geom {
        b,
        ci,
        co,
        h,
        w,
        pad,
        ho,
        wo,
        th,
        tw,
        rows,
        tasks: th.div_ceil(rows),
    };
    let (x, weight, bias) = (contiguous(x), contiguous(weight), contiguous(bias));
    let (x, bias) = (values(&x), values(&bias));
    let u = cached_filters(&weight, g);
    // Output strips `[B][task][Co][4·rows][wo]`, one chunk per task.
    let strip = g.co * 4 * g.rows * g.wo;
    let mut strips = zeroed(g.b * g.tasks * strip);
    strips.par_chunks_mut(strip).enumerate().for_each_init(
        || Scratch::new(g),
        |scratch, (task, out)| {
            let (b, ty0) = (task / g.tasks, (task % g.tasks) * g.rows);
            let valid = g.rows.min(g.th - ty0);
            let image = &x[b * g.ci * g.h * g.w..][..g.ci * g.h * g.w];
            input_tiles(image, ty0, valid, g, scratch);
            let nt = g.nt();
            // M[ξ] (Co × nt) = U[ξ] (Co × Ci, row-major) · V[ξ] (Ci × nt: V is `[Ci][ξ][nt]`,
            // row stride 36·nt). M is `[Co][ξ][nt]` (row stride 36·nt), so the output transform
            // of one channel reads one contiguous block.
            for xi in 0..XI {
                matmul(
                    (g.co, valid * g.tw, g.ci),
                    &u[xi * g.co * g.ci..],
                    (g.ci, 1),
                    &scratch.v[xi * nt..],
                    XI * nt,
                    &mut scratch.m[xi * nt..],
                    XI * nt,
                );
            }
            output_strip(&scratch.m, bias, valid, g, &mut scratch.frame, out);
        },
    );
    // Strips to planes.
    let plane = g.ho * g.wo;
    let mut y = zeroed(g.b * g.co * plane);
    y.par_chunks_mut(plane).enumerate().for_each(|(bo, out)| {
        let (b, o) = (bo / g.co, bo % g.co);
        for (row, dst) in out.chunks_exact_mut(g.wo).enumerate() {
            let (task, r) = (row / (4 * g.rows), row % (4 * g.rows));
            let src = (b * g.tasks + task) * strip + (o * 4 * g.rows + r) * g.wo;
            dst.copy_from_slice(&strips[src..][..g.wo]);
        }
    });
    tensor(y, vec![g.b, g.co, g.ho, g.wo])
}

/// One task's buffers, reused across its tasks.
struct Scratch {
    /// A zero frame around one channel's input rows (`4·rows + 2` × [`frame_cols`]).
    padded: Vec<f32>,
    /// Transformed tiles `[Ci][ξ][nt]`.
    v: Vec<f32>,
    /// Products `[Co][ξ][nt]`.
    m: Vec<f32>,
    /// Four output rows as wide as the lane groups.
    frame: Vec<f32>,
}

impl Scratch {
    fn new(g: Geom) -> Self {
        let nt = g.nt();
        Scratch {
            padded: vec![0.0; (4 * g.rows + 2) * frame_cols(g)],
            v: vec![0.0; g.ci * XI * nt],
            m: vec![0.0; XI * g.co * nt],
            frame: vec![0.0; 4 * 4 * lane_cols(g)],
        }
    }
}

/// Transformed filters kept for reuse, at most this many values in all (paper-256's generator
/// needs 45 M): a model's weights do not change between inference calls, and transforming
/// them again cost a tenth of a pass.
const CACHE_VALUES: usize = 64 << 20;

/// One cached transform: the weight tensor it was made from (a clone, sharing its buffer) and
/// its [`filter_transform`].
struct CachedFilters {
    weight: FlexTensor,
    u: Arc<Vec<f32>>,
}

static CACHE: Mutex<VecDeque<CachedFilters>> = Mutex::new(VecDeque::new());

/// [`filter_transform`] of `weight`, reused while the same weight buffer is used.
///
/// Sound because each entry holds a clone of its weight tensor: the buffer then cannot be freed
/// (so its address cannot be reused by other values) nor changed in place (Flex writes in place
/// only into uniquely held buffers). Entries leave first in, first out.
fn cached_filters(weight: &FlexTensor, g: Geom) -> Arc<Vec<f32>> {
    let w = values(weight);
    let same = |e: &CachedFilters| {
        let v = values(&e.weight);
        v.as_ptr() == w.as_ptr() && v.len() == w.len()
    };
    // A poisoned lock only means another thread panicked while holding it; the cache stays
    // usable (entries are pushed whole).
    let cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = cache.iter().find(|e| same(e)) {
        return e.u.clone();
    }
    drop(cache);
    let u = Arc::new(filter_transform(w, g));
    if u.len() > CACHE_VALUES {
        return u;
    }
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    let mut total: usize = cache.iter().map(|e| e.u.len()).sum();
    while total + u.len() > CACHE_VALUES {
        match cache.pop_front() {
            Some(old) => total -= old.u.len(),
            None => break,
        }
    }
    cache.push_back(CachedFilters {
        weight: weight.clone(),
        u: u.clone(),
    });
    u
}

/// `U[ξ][o][i] = (G g Gᵀ)[ξ]` for the filter `g` of output `o` and input `i`: each `U[ξ]` a
/// row-major `Co × Ci` matrix, as the products read it.
fn filter_transform(w: &[f32], g: Geom) -> Vec<f32> {
    let filters = g.co * g.ci;
    // Per filter first (`[o·Ci + i][ξ]`)…
    let mut per_filter = zeroed(filters * XI);
    per_filter
        .par_chunks_mut(XI * 64)
        .zip(w.par_chunks(9 * 64))
        .for_each(|(out, k)| {
            for (out, k) in out.chunks_exact_mut(XI).zip(k.chunks_exact(9)) {
                // G applied to the columns (3×3 → 6×3), then to the rows (6×3 → 6×6).
                let cols: [[f32; 6]; 3] =
                    std::array::from_fn(|c| g_col([k[c], k[3 + c], k[6 + c]]));
                for r in 0..6 {
                    out[r * 6..][..6].copy_from_slice(&g_col([cols[0][r], cols[1][r], cols[2][r]]));
                }
            }
        });
    // …then transposed in blocks of 16 filters (one 2.3 KB block in L1 serves 6 positions), 6
    // positions per task.
    let mut u = zeroed(filters * XI);
    u.par_chunks_mut(filters * 6)
        .enumerate()
        .for_each(|(part, out)| {
            for f0 in (0..filters).step_by(16) {
                let n = (filters - f0).min(16);
                for (j, row) in per_filter[f0 * XI..][..n * XI].chunks_exact(XI).enumerate() {
                    for p in 0..6 {
                        out[p * filters + f0 + j] = row[part * 6 + p];
                    }
                }
            }
        });
    u
}

/// Blocks per row rounded up to whole lane groups.
fn lane_cols(g: Geom) -> usize {
    g.tw.div_ceil(LANES) * LANES
}

/// Width of the zero frame the input tiles are gathered from.
fn frame_cols(g: Geom) -> usize {
    4 * lane_cols(g) + 2
}

/// `V[i][ξ][t] = (Bᵀ d B)[ξ]` for the 6×6 input tile `d` of block `t` (of the task's `valid`
/// block rows from `ty0`) in channel `i` of `image` `[Ci, H, W]`. Tiles start every 4 cells at
/// `-pad` and read zeros outside the input.
fn input_tiles(image: &[f32], ty0: usize, valid: usize, g: Geom, s: &mut Scratch) {
    let (nt, pw) = (g.nt(), frame_cols(g));
    // Input rows of the frame: 4·ty0 − pad onwards.
    let top = (4 * ty0) as isize - g.pad as isize;
    for (i, out) in s.v.chunks_exact_mut(XI * nt).enumerate() {
        let plane = &image[i * g.h * g.w..][..g.h * g.w];
        // Copy the rows the tiles read into the frame; rows outside the plane stay zero.
        for fr in 0..4 * valid + 2 {
            let y = top + fr as isize;
            let row = &mut s.padded[fr * pw..][..pw];
            if y < 0 || y as usize >= g.h {
                row.fill(0.0);
            } else {
                row[g.pad..][..g.w].copy_from_slice(&plane[y as usize * g.w..][..g.w]);
            }
        }
        for tr in 0..valid {
            for tx0 in (0..g.tw).step_by(LANES) {
                let n = (g.tw - tx0).min(LANES);
                let t0 = tr * g.tw + tx0;
                let base = 4 * tr * pw + 4 * tx0;
                // d[r][c][l]: the tile of block tx0 + l at (r, c).
                let mut d = [[[0f32; LANES]; 6]; 6];
                for (r, dr) in d.iter_mut().enumerate() {
                    let src = &s.padded[base + r * pw..][..4 * LANES + 2];
                    for (c, dc) in dr.iter_mut().enumerate() {
                        for (l, v) in dc.iter_mut().enumerate() {
                            *v = src[4 * l + c];
                        }
                    }
                }
                // Bᵀ on the columns, then on the rows.
                let mut cols = [[[0f32; LANES]; 6]; 6];
                for c in 0..6 {
                    let col = bt_lanes(std::array::from_fn(|r| &d[r][c]));
                    for r in 0..6 {
                        cols[r][c] = col[r];
                    }
                }
                for (r, cr) in cols.iter().enumerate() {
                    let row = bt_lanes(std::array::from_fn(|c| &cr[c]));
                    for (c, vals) in row.iter().enumerate() {
                        out[(r * 6 + c) * nt + t0..][..n].copy_from_slice(&vals[..n]);
                    }
                }
            }
        }
    }
}

/// `Y = Aᵀ m A + bias` for the task's `valid` block rows, into its strip `[Co][4·rows][wo]`.
fn output_strip(
    m: &[f32],
    bias: &[f32],
    valid: usize,
    g: Geom,
    frame: &mut [f32],
    out: &mut [f32],
) {
    let (nt, fw) = (g.nt(), 4 * lane_cols(g));
    for (o, strip) in out.chunks_exact_mut(4 * g.rows * g.wo).enumerate() {
        for tr in 0..valid {
            for tx0 in (0..g.tw).step_by(LANES) {
                let n = (g.tw - tx0).min(LANES);
                let t0 = o * XI * nt + tr * g.tw + tx0;
                let mm: [Lanes; XI] = std::array::from_fn(|xi| {
                    let mut lanes = [0f32; LANES];
                    lanes[..n].copy_from_slice(&m[t0 + xi * nt..][..n]);
                    lanes
                });
                // Aᵀ on the columns (6×6 → 4×6), then on the rows (4×6 → 4×4).
                let mut cols = [[[0f32; LANES]; 6]; 4];
                for c in 0..6 {
                    let col = at_lanes(std::array::from_fn(|r| &mm[r * 6 + c]));
                    for r in 0..4 {
                        cols[r][c] = col[r];
                    }
                }
                for (r, cr) in cols.iter().enumerate() {
                    let row = at_lanes(std::array::from_fn(|c| &cr[c]));
                    let dst = &mut frame[r * fw + 4 * tx0..][..4 * LANES];
                    for (l, px) in dst.chunks_exact_mut(4).enumerate() {
                        for (c, p) in px.iter_mut().enumerate() {
                            *p = row[c][l] + bias[o];
                        }
                    }
                }
            }
            for r in 0..4 {
                strip[(4 * tr + r) * g.wo..][..g.wo].copy_from_slice(&frame[r * fw..][..g.wo]);
            }
        }
    }
}

type Lanes = [f32; LANES];

/// `a·x + b·y + …` lane by lane: the transforms' only operation, written so it vectorises.
#[inline(always)]
fn comb<const N: usize>(terms: [(f32, &Lanes); N]) -> Lanes {
    let mut out = [0f32; LANES];
    for (k, v) in terms {
        for l in 0..LANES {
            out[l] += k * v[l];
        }
    }
    out
}

/// `Bᵀ · d` for one 6-vector of `LANES` input tiles at once.
#[inline(always)]
fn bt_lanes(d: [&Lanes; 6]) -> [Lanes; 6] {
    [
        comb([(4.0, d[0]), (-5.0, d[2]), (1.0, d[4])]),
        comb([(-4.0, d[1]), (-4.0, d[2]), (1.0, d[3]), (1.0, d[4])]),
        comb([(4.0, d[1]), (-4.0, d[2]), (-1.0, d[3]), (1.0, d[4])]),
        comb([(-2.0, d[1]), (-1.0, d[2]), (2.0, d[3]), (1.0, d[4])]),
        comb([(2.0, d[1]), (-1.0, d[2]), (-2.0, d[3]), (1.0, d[4])]),
        comb([(4.0, d[1]), (-5.0, d[3]), (1.0, d[5])]),
    ]
}

/// `Aᵀ · m` for one 6-vector of `LANES` transformed products at once.
#[inline(always)]
fn at_lanes(m: [&Lanes; 6]) -> [Lanes; 4] {
    [
        comb([
            (1.0, m[0]),
            (1.0, m[1]),
            (1.0, m[2]),
            (1.0, m[3]),
            (1.0, m[4]),
        ]),
        comb([(1.0, m[1]), (-1.0, m[2]), (2.0, m[3]), (-2.0, m[4])]),
        comb([(1.0, m[1]), (1.0, m[2]), (4.0, m[3]), (4.0, m[4])]),
        comb([
            (1.0, m[1]),
            (-1.0, m[2]),
            (8.0, m[3]),
            (-8.0, m[4]),
            (1.0, m[5]),
        ]),
    ]
}

/// `G · g` for one 3-vector of a filter (F(4, 3)'s interpolation points 0, ±1, ±2, ∞).
#[inline(always)]
fn g_col(k: [f32; 3]) -> [f32; 6] {
    let (a, b, c) = (k[0], k[1], k[2]);
    [
        a / 4.0,
        -(a + b + c) / 6.0,
        -(a - b + c) / 6.0,
        a / 24.0 + b / 12.0 + c / 6.0,
        a / 24.0 - b / 12.0 + c / 6.0,
        c,
    ]
}

/// `dst (m × n, row stride dst_rs) = A (m × k, strides a_rs, a_cs) · B (k × n, row stride
/// b_rs, unit column stride)`, on the calling thread (tasks run in parallel).
fn matmul(
    (m, n, k): (usize, usize, usize),
    a: &[f32],
    a_strides: (usize, usize),
    b: &[f32],
    b_rs: usize,
    dst: &mut [f32],
    dst_rs: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(n <= dst_rs && (m - 1) * dst_rs + n <= dst.len());
    // SAFETY: `dst` is written at `i·dst_rs + j` for `i < m`, `j < n`, in bounds by the assert,
    // and is a unique borrow, so it overlaps neither input.
    unsafe {
        gemm_raw(
            (m, n, k),
            dst.as_mut_ptr(),
            dst_rs,
            (a, a_strides),
            (b, (b_rs, 1)),
            gemm::Parallelism::None,
        );
    }
}
