//! Fast paths of the pixel (`pseudoslam`) engine and the beam-direction cache of both engines.
//!
//! Why: a PseudoSLAM scan is ~6,000 (gym) to ~32,000 (demo) samples, each a rounding, a
//! ground-truth lookup and a map write. Here the ground truth is one byte per cell with a border
//! of "outside" cells wide enough for a whole beam, so the inner loop needs no bounds tests, and
//! the same byte remembers whether the error-free map has seen the cell (in overwrite mode every
//! write to a cell stores the same ground-truth value, so a seen cell never needs another write).

use crate::world::World;

/// Ground truth: an obstacle (outside cells are obstacles too, as `World::is_occupied_cell`).
pub(crate) const OCC: u8 = 1;
/// Outside the world's grid (a beam stops there without a hit).
pub(crate) const OUT: u8 = 2;
/// The error-free overwrite map has observed this cell (a cache: set ⇒ observed).
pub(crate) const SEEN: u8 = 4;

/// 1.5·2⁵²: adding it rounds to an integer in the FPU's default round-to-nearest-even mode
/// (exact for |x| < 2⁵¹), and the sum's low 32 mantissa bits are that integer.
const MAGIC: f64 = 6_755_399_441_055_744.0;

/// Round half to even, exactly as `f64::round_ties_even`, without the libm `rint` call the
/// baseline x86-64 target makes for it.
#[inline(always)]
pub(crate) fn round_half_even(x: f64) -> f64 {
    if x.abs() < 2_251_799_813_685_248.0 {
        (x + MAGIC) - MAGIC
    } else {
        x.round_ties_even()
    }
}

/// `x.round_ties_even() as i64` for |x| < 2³¹, without branches: the low 32 bits of x + 1.5·2⁵².
#[inline(always)]
fn round_small(x: f64) -> i64 {
    (x + MAGIC).to_bits() as u32 as i32 as i64
}

/// Largest grid side the padded fast path takes (its coordinates must stay below 2³¹).
const MAX_SIDE: usize = 1 << 29;

/// The pixel engine's ground truth with a border of `pad` outside cells on every side.
#[derive(Clone, Debug)]
pub(crate) struct PixelGrid {
    width: usize,
    height: usize,
    pad: usize,
    stride: usize,
    /// Largest beam length (samples) the border was sized for.
    range_px: usize,
    cells: Vec<u8>,
}

impl PixelGrid {
    /// The ground truth of `world`, padded for beams of up to `range_px` samples; `None` for
    /// grids or ranges too large for its 32-bit coordinate rounding (the checked path serves
    /// those).
    pub(crate) fn new(world: &World, range_px: usize) -> Option<PixelGrid> {
        let m = world.meta();
        if m.width.max(m.height).max(range_px) > MAX_SIDE {
            return None;
        }
        // Samples lie within range_px + 1 cells of a pose in the zone [-1, w] × [-1, h].
        let pad = range_px + 3;
        let stride = m.width + 2 * pad;
        let rows = m.height + 2 * pad;
        let mut cells = vec![OUT | OCC; stride * rows];
        let occ = world.occupied();
        for iy in 0..m.height {
            let row = &mut cells[(iy + pad) * stride + pad..][..m.width];
            for (c, &o) in row.iter_mut().zip(&occ[iy * m.width..][..m.width]) {
                *c = if o { OCC } else { 0 };
            }
        }
        Some(PixelGrid {
            width: m.width,
            height: m.height,
            pad,
            stride,
            range_px,
            cells,
        })
    }

    /// Forget every SEEN mark (the error-free map was cleared).
    pub(crate) fn clear_seen(&mut self) {
        self.cells.iter_mut().for_each(|c| *c &= !SEEN);
    }

    /// Do all samples of beams of at most `range_px` from pixel position (col, row) fall in the
    /// padded area? (False for non-finite positions.)
    #[inline]
    pub(crate) fn in_zone(&self, col: f64, row: f64, range_px: usize) -> bool {
        range_px <= self.range_px
            && (-1.0..=self.width as f64).contains(&col)
            && (-1.0..=self.height as f64).contains(&row)
    }

    /// Index of the sample at radius `rf` from (col, row) along (c, s), for positions in the
    /// zone (every sample then lies in the padded area).
    #[inline(always)]
    fn sample(&self, col: f64, row: f64, s: f64, c: f64, rf: f64) -> (i64, i64, usize) {
        let ix = round_small(col + c * rf);
        let iy = round_small(row + s * rf);
        let i = (iy + self.pad as i64) * self.stride as i64 + ix + self.pad as i64;
        (ix, iy, i as usize)
    }

    /// PseudoSLAM beam (see `Simulator::grid_beam`) from a position in the zone: index of the
    /// last sample and whether it is an obstacle hit (r = 0 never counts).
    #[inline]
    pub(crate) fn cast(
        &self,
        col: f64,
        row: f64,
        s: f64,
        c: f64,
        range_px: usize,
    ) -> (usize, bool) {
        let mut rf = 0.0;
        for r in 0..=range_px {
            let (_, _, i) = self.sample(col, row, s, c, rf);
            rf += 1.0;
            let b = self.cells[i];
            if b & OUT != 0 {
                return (r.saturating_sub(1), false);
            }
            if r > 0 && b & OCC != 0 {
                return (r, true);
            }
        }
        (range_px, false)
    }

    /// First sample index that beams of [`Self::cast_and_mark`] from (col, row) in the zone
    /// must walk: every earlier sample is a seen free cell (no write, no hit), found from the
    /// square rings of cells around the position's cell that are all seen and free.
    ///
    /// Why it is exact: if rings 0..k−1 are all seen free, every cell centre within Euclidean
    /// distance k − 1 of the position is (its ring index is at most that distance + ½ < k), and
    /// sample r lies within r + √½ of the position (rounding moves it at most ½ per axis), so
    /// samples with r + √½ ≤ k − 1 (with a margin for float error) are seen free cells.
    pub(crate) fn first_sample(&self, col: f64, row: f64, range_px: usize) -> usize {
        let (cx, cy) = (round_small(col), round_small(row));
        let k_max = range_px.min(self.range_px) as i64;
        let mut k = 0i64;
        while k <= k_max && self.ring_seen_free(cx, cy, k) {
            k += 1;
        }
        let skip = k as f64 - 1.0 - std::f64::consts::FRAC_1_SQRT_2 - 1e-6;
        if skip < 0.0 {
            0
        } else {
            (skip.floor() as usize + 1).min(range_px)
        }
    }

    /// Are all cells at Chebyshev distance exactly `k` from cell (cx, cy) seen free cells?
    fn ring_seen_free(&self, cx: i64, cy: i64, k: i64) -> bool {
        let row = |iy: i64, x0: i64, x1: i64| {
            let i0 = ((iy + self.pad as i64) * self.stride as i64 + x0 + self.pad as i64) as usize;
            let n = (x1 - x0 + 1) as usize;
            self.cells[i0..i0 + n].iter().all(|&b| b == SEEN)
        };
        if k == 0 {
            return row(cy, cx, cx);
        }
        if !row(cy - k, cx - k, cx + k) || !row(cy + k, cx - k, cx + k) {
            return false;
        }
        (cy - k + 1..cy + k).all(|iy| row(iy, cx - k, cx - k) && row(iy, cx + k, cx + k))
    }

    /// Cast one beam from a position in the zone and write its samples into the error-free
    /// overwrite map, calling `observe(ix, iy, occupied)` once per cell not yet SEEN. Same
    /// samples and values as casting first and writing samples `0..=last` after; walking starts
    /// at sample `first` (from [`Self::first_sample`]: the ones before are seen free cells).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn cast_and_mark(
        &mut self,
        col: f64,
        row: f64,
        s: f64,
        c: f64,
        first: usize,
        range_px: usize,
        mut observe: impl FnMut(i64, i64, bool),
    ) {
        let mut rf = first as f64;
        for r in first..=range_px {
            let (ix, iy, i) = self.sample(col, row, s, c, rf);
            rf += 1.0;
            let b = self.cells[i];
            if b == SEEN {
                continue; // the common case: a free cell already in the map
            }
            if b & OUT != 0 {
                return;
            }
            if b & SEEN == 0 {
                self.cells[i] = b | SEEN;
                observe(ix, iy, b & OCC != 0);
            }
            if r > 0 && b & OCC != 0 {
                return;
            }
        }
    }
}

/// Beam direction tables per heading, so that sines and cosines are computed once per distinct
/// yaw (a forward move keeps the heading; discrete turns revisit the same headings). Keyed by
/// the yaw's bits: a hit returns exactly the values a fresh computation would.
#[derive(Clone, Debug, Default)]
pub(crate) struct DirCache {
    keys: Vec<u64>,
    /// `[sin φ_k, cos φ_k]` with φ_k = yaw − offset_k.
    tables: Vec<Vec<[f64; 2]>>,
    next: usize,
}

/// Headings kept: 36 ten-degree headings of the discrete actions, twice over for the bit
/// variants that turning back and forth produces.
const DIR_CACHE_LEN: usize = 72;

impl DirCache {
    /// Index of the table for `yaw` (computed now if absent).
    pub(crate) fn index(&mut self, yaw: f64, offsets: &[f64]) -> usize {
        let key = yaw.to_bits();
        if let Some(j) = self.keys.iter().position(|&k| k == key) {
            return j;
        }
        let table = directions(yaw, offsets);
        if self.keys.len() < DIR_CACHE_LEN {
            self.keys.push(key);
            self.tables.push(table);
            self.keys.len() - 1
        } else {
            let j = self.next;
            self.next = (self.next + 1) % DIR_CACHE_LEN;
            self.keys[j] = key;
            self.tables[j] = table;
            j
        }
    }

    pub(crate) fn table(&self, j: usize) -> &[[f64; 2]] {
        &self.tables[j]
    }

    /// The yaw slot `j` holds.
    pub(crate) fn yaw(&self, j: usize) -> f64 {
        f64::from_bits(self.keys[j])
    }

    /// The table for `yaw` if cached.
    pub(crate) fn find(&self, yaw: f64) -> Option<&[[f64; 2]]> {
        let key = yaw.to_bits();
        self.keys
            .iter()
            .position(|&k| k == key)
            .map(|j| self.tables[j].as_slice())
    }
}

/// `[sin φ_k, cos φ_k]` for φ_k = yaw − offset_k.
pub(crate) fn directions(yaw: f64, offsets: &[f64]) -> Vec<[f64; 2]> {
    offsets
        .iter()
        .map(|a| {
            let phi = yaw - a;
            [phi.sin(), phi.cos()]
        })
        .collect()
}

/// Which beams the error-free overwrite map has already taken from the current pixel position.
///
/// Why: turning in place (most actions of a random or exploring policy) scans from the same
/// position with headings 10° apart, so most beams of a scan repeat a beam of the previous one.
/// A beam from the same position with bit-identical direction visits the same samples, all of
/// them already SEEN, so skipping it changes nothing. Directions are interned to small ids once
/// per direction table, so the test is one array read per beam. A table is interned only when
/// a second scan from the same position uses it, so scans from ever-new positions with
/// ever-new headings (random poses, continuous motion) pay nothing for it.
#[derive(Clone, Debug, Default)]
pub(crate) struct BeamMemo {
    ids: std::collections::HashMap<(u64, u64), u32, FastHash>,
    /// Per DirCache slot: the yaw bits it was built for and its beams' direction ids.
    slots: Vec<(u64, Vec<u32>)>,
    /// Per direction id: the position stamp at which the beam was fully marked.
    done: Vec<u32>,
    pos: (u64, u64),
    stamp: u32,
}

/// Interned directions kept before the memo starts over (bounds its memory to a few MB).
const MAX_DIRECTIONS: usize = 1 << 16;

/// A multiplicative hash for the interner's keys (float bits; no adversary, and SipHash would
/// cost more than the beams it saves).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct FastHash;

impl std::hash::BuildHasher for FastHash {
    type Hasher = FastHasher;
    fn build_hasher(&self) -> FastHasher {
        FastHasher(0)
    }
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct FastHasher(u64);

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl BeamMemo {
    /// Forget every beam (the error-free map was cleared).
    pub(crate) fn invalidate(&mut self) {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.done.iter_mut().for_each(|d| *d = 0);
            self.stamp = 1;
        }
    }

    /// Prepare a scan from pixel position (col, row) with the directions of DirCache slot `j`
    /// (built for `yaw`); returns the beams' ids, their done stamps and the current stamp, or
    /// `None` for a first scan from a new position with a table not interned yet (nothing to
    /// skip, nothing recorded).
    pub(crate) fn begin(
        &mut self,
        col: f64,
        row: f64,
        j: usize,
        yaw: f64,
        table: &[[f64; 2]],
    ) -> Option<(&[u32], &mut [u32], u32)> {
        let pos = (col.to_bits(), row.to_bits());
        let key = yaw.to_bits();
        let interned = self
            .slots
            .get(j)
            .is_some_and(|s| s.0 == key && s.1.len() == table.len());
        if pos != self.pos || self.stamp == 0 {
            self.pos = pos;
            self.invalidate();
            if !interned {
                return None;
            }
        }
        if !interned {
            if self.ids.len() + table.len() > MAX_DIRECTIONS {
                self.ids.clear();
                self.slots.clear();
                self.done.clear();
                self.invalidate();
            }
            if self.slots.len() <= j {
                self.slots.resize(j + 1, (0, Vec::new()));
            }
            let ids = &mut self.ids;
            let done = &mut self.done;
            let list = table
                .iter()
                .map(|d| {
                    *ids.entry((d[0].to_bits(), d[1].to_bits()))
                        .or_insert_with(|| {
                            done.push(0);
                            (done.len() - 1) as u32
                        })
                })
                .collect();
            self.slots[j] = (key, list);
        }
        Some((&self.slots[j].1, &mut self.done, self.stamp))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_half_even_matches_the_std_rounding() {
        let mut xs = vec![
            0.5,
            1.5,
            2.5,
            -0.5,
            -1.5,
            -2.5,
            0.49999999999999994,
            3.5000000000000004,
            -7.499999999999999,
            1e15 + 0.5,
            2f64.powi(51) + 1.5,
            2f64.powi(51) - 0.5,
            -(2f64.powi(51) - 0.5),
            2f64.powi(51) - 1.5,
            -(2f64.powi(52)) - 0.5,
            1e300,
            f64::INFINITY,
            -0.0,
        ];
        for k in 0..2000 {
            let x = (k as f64 - 1000.0) * 0.25 + (k % 7) as f64 * 1e-13;
            xs.push(x);
            xs.push((k as f64 * 0.7).sin() * 300.0);
        }
        for x in xs {
            // == also equates ±0, which convert to the same integer cell.
            assert!(round_half_even(x) == x.round_ties_even(), "{x}");
        }
        assert!(round_half_even(f64::NAN).is_nan());
    }

    #[test]
    fn dir_cache_returns_fresh_values_and_evicts() {
        let offsets = [-0.5, 0.0, 0.25];
        let mut c = DirCache::default();
        let j = c.index(0.3, &offsets);
        assert_eq!(c.table(j), directions(0.3, &offsets).as_slice());
        assert_eq!(c.index(0.3, &offsets), j);
        for k in 0..200 {
            let yaw = k as f64 * 0.01;
            let j = c.index(yaw, &offsets);
            assert_eq!(c.table(j), directions(yaw, &offsets).as_slice());
            assert_eq!(c.find(yaw), Some(directions(yaw, &offsets).as_slice()));
        }
        assert!(c.keys.len() == DIR_CACHE_LEN);
        assert!(c.find(0.3).is_none());
    }

    #[test]
    fn beam_memo_keeps_ids_per_direction_and_forgets_on_move_and_overflow() {
        let offsets: Vec<f64> = (0..180).map(|k| (k as f64 - 90.0).to_radians()).collect();
        let mut dirs = DirCache::default();
        let mut memo = BeamMemo::default();
        let (j0, j1) = (dirs.index(0.0, &offsets), dirs.index(0.5, &offsets));
        // First scan at a new position with a fresh table: no memo.
        assert!(memo.begin(1.0, 2.0, j0, 0.0, dirs.table(j0)).is_none());
        let (ids, done, stamp) = memo.begin(1.0, 2.0, j0, 0.0, dirs.table(j0)).unwrap();
        assert_eq!(ids.len(), 180);
        let id = ids[7] as usize;
        assert_ne!(done[id], stamp);
        done[id] = stamp;
        let (ids, done, stamp) = memo.begin(1.0, 2.0, j0, 0.0, dirs.table(j0)).unwrap();
        assert_eq!(done[ids[7] as usize], stamp, "same position: remembered");
        assert_ne!(done[ids[8] as usize], stamp);
        // An interned table is used from the first scan at a new position, but marks are gone.
        let (ids, done, stamp) = memo.begin(1.5, 2.0, j0, 0.0, dirs.table(j0)).unwrap();
        assert_ne!(done[ids[7] as usize], stamp, "moved: forgotten");
        // Equal direction bits share an id across tables.
        let t0: Vec<[f64; 2]> = dirs.table(j0).to_vec();
        let t1: Vec<[f64; 2]> = dirs.table(j1).to_vec();
        let ids0 = ids.to_vec();
        let ids1 = memo.begin(1.5, 2.0, j1, 0.5, &t1).unwrap().0.to_vec();
        for a in 0..180 {
            for b in 0..180 {
                assert_eq!(ids0[a] == ids1[b], t0[a] == t1[b]);
            }
        }
        memo.invalidate();
        let (ids, done, stamp) = memo.begin(1.5, 2.0, j0, 0.0, dirs.table(j0)).unwrap();
        assert!(ids.iter().all(|&i| done[i as usize] != stamp));
        // Enough distinct headings to overflow the interner: it starts over, ids stay valid.
        for k in 0..(MAX_DIRECTIONS / 180 + 5) {
            let yaw = 1.0 + k as f64 * 1e-3;
            let j = dirs.index(yaw, &offsets);
            let t = dirs.table(j).to_vec();
            let _ = memo.begin(3.0, 3.0, j, yaw, &t);
            let (ids, done, _) = memo.begin(3.0, 3.0, j, yaw, &t).unwrap();
            assert_eq!(ids.len(), 180);
            assert!(ids.iter().all(|&i| (i as usize) < done.len()));
        }
        assert!(memo.ids.len() <= MAX_DIRECTIONS);
    }

    #[test]
    fn first_sample_skips_only_seen_free_samples() {
        let (w, h, range_px) = (60usize, 50usize, 20usize);
        let pad = range_px + 3;
        let stride = w + 2 * pad;
        let mut cells = vec![OUT | OCC; stride * (h + 2 * pad)];
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as f64 / (1u64 << 31) as f64
        };
        for iy in 0..h {
            for ix in 0..w {
                // Mostly seen free cells, a few unseen or obstacles.
                let u = next();
                cells[(iy + pad) * stride + ix + pad] = if u < 0.004 {
                    OCC | SEEN
                } else if u < 0.008 {
                    0
                } else {
                    SEEN
                };
            }
        }
        let g = PixelGrid {
            width: w,
            height: h,
            pad,
            stride,
            range_px,
            cells,
        };
        let mut skipped = 0;
        for _ in 0..3000 {
            let col = -1.0 + next() * (w as f64 + 1.0);
            let row = -1.0 + next() * (h as f64 + 1.0);
            let first = g.first_sample(col, row, range_px);
            skipped += first;
            for k in 0..90 {
                let phi = k as f64 * 4.0f64.to_radians() + next() * 0.01;
                let (s, c) = phi.sin_cos();
                for r in 0..first {
                    let (_, _, i) = g.sample(col, row, s, c, r as f64);
                    assert_eq!(g.cells[i], SEEN, "({col}, {row}) r {r} < first {first}");
                }
            }
        }
        assert!(skipped > 3000, "skips something: {skipped}");
    }
}
