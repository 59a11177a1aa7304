//! Exact nearest-neighbour lookup on a voxel hash, for GICP's correspondence search.
//!
//! GICP queries the target once per source point and outer iteration, at points that lie within
//! a few centimetres of the target's surfaces once the alignment is close. Such a query is
//! answered from the query's own cell and the few neighbouring cells whose nearest face is
//! closer than the best point found so far (typically 1–4 hash lookups), which is cheaper than
//! descending a k-d tree. A query whose answer cannot be proven from the 3×3×3 block around it
//! (its nearest point is farther than the block's guaranteed radius) is left to the tree, so
//! results are always the exact nearest neighbour.

use rayon::prelude::*;

use super::Point;
use super::keymap::KeyMap;

/// Half the key range per axis (21 bits each); cells beyond it are not stored.
const B: i64 = 1 << 20;

#[inline]
fn cell_of(p: &Point, inv: f64) -> Option<[i64; 3]> {
    let mut c = [0i64; 3];
    for (ci, &v) in c.iter_mut().zip(p) {
        let f = v as f64 * inv;
        if !(f > -(B as f64) + 2.0 && f < B as f64 - 2.0) {
            return None;
        }
        // floor() without the libm call (no SSE4.1 rounding on the baseline target).
        let t = f as i64;
        *ci = if (t as f64) > f { t - 1 } else { t };
    }
    Some(c)
}

/// Squared distances from `q` to the points `(xs[i], ys[i], zs[i])` into `out` (as many as the
/// shortest slice), always summed x, y, z in this order, so every search gets the same bits;
/// one loop over separate coordinate arrays, which the compiler vectorises.
#[inline(always)]
fn sq_distances(xs: &[f32], ys: &[f32], zs: &[f32], q: &Point, out: &mut [f32]) {
    for (((o, &x), &y), &z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
        let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
        *o = dx * dx + dy * dy + dz * dz;
    }
}

fn pack(c: [i64; 3]) -> u64 {
    (((c[0] + B) as u64) << 42) | (((c[1] + B) as u64) << 21) | (c[2] + B) as u64
}

/// The 27 cells of a block as offsets + 1, own cell first, then faces, edges, corners: near
/// cells first fill the k-th distance early, so farther ones are skipped more often.
const NEIGHBOURS: [[usize; 3]; 27] = {
    let mut out = [[1usize; 3]; 27];
    let mut n = 0;
    let mut ring = 0;
    while ring <= 3 {
        let mut i = 0;
        while i < 27 {
            let o = [i / 9, (i / 3) % 3, i % 3];
            let off = (o[0] != 1) as usize + (o[1] != 1) as usize + (o[2] != 1) as usize;
            if off == ring {
                out[n] = o;
                n += 1;
            }
            i += 1;
        }
        ring += 1;
    }
    out
};

/// The `k` smallest `(d², index)` pairs seen so far, ascending (insertion into a fixed array:
/// k is 10–20 and most candidates are rejected by one comparison with the worst kept).
pub struct TopK {
    d2: Vec<f32>,
    idx: Vec<u32>,
    n: usize,
}

impl TopK {
    pub fn new(k: usize) -> Self {
        let k = k.max(1);
        TopK {
            d2: vec![f32::INFINITY; k],
            idx: vec![0; k],
            n: 0,
        }
    }

    pub fn clear(&mut self) {
        self.d2.fill(f32::INFINITY);
        self.n = 0;
    }

    pub fn is_full(&self) -> bool {
        self.n == self.d2.len()
    }

    /// Squared distance of the worst kept item once full, else infinity.
    pub fn worst(&self) -> f32 {
        self.d2[self.d2.len() - 1]
    }

    pub fn indices(&self) -> &[u32] {
        &self.idx[..self.n]
    }

    #[inline]
    pub fn push(&mut self, d2: f32, idx: u32) {
        let last = self.d2.len() - 1;
        if d2 >= self.d2[last] {
            return;
        }
        let mut i = last;
        while i > 0 && self.d2[i - 1] > d2 {
            self.d2[i] = self.d2[i - 1];
            self.idx[i] = self.idx[i - 1];
            i -= 1;
        }
        self.d2[i] = d2;
        self.idx[i] = idx;
        self.n = (self.n + 1).min(self.d2.len());
    }
}

/// Scratch for [`NnGrid::self_knn`]: one block's candidates (SoA), a query's distances to
/// them, and its selected neighbours.
#[derive(Default)]
struct Block {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    i: Vec<u32>,
    d: Vec<f32>,
    sel: Vec<(f32, u32)>,
    nn: Vec<u32>,
}

impl Block {
    /// The `k` smallest of `d` into `nn` (as point indices, ascending, ties in candidate
    /// order); returns the k-th squared distance, `None` with fewer than `k` candidates. A
    /// radius holding at least `k` candidates is found by counting passes from `guess`
    /// (updated for the next query), then only the candidates within it are sorted.
    fn select(&mut self, k: usize, guess: &mut f32) -> Option<f32> {
        if self.d.len() < k {
            return None;
        }
        // A sum of 0/1 (not `filter().count()`) so the pass vectorises.
        let count = |r2: f32| self.d.iter().map(|&v| (v <= r2) as u32).sum::<u32>() as usize;
        let (mut lo, mut hi) = (0f32, f32::INFINITY);
        let mut r2 = guess.max(f32::MIN_POSITIVE);
        for _ in 0..12 {
            let n = count(r2);
            if n < k {
                lo = r2;
            } else {
                hi = r2;
                if 2 * n <= 3 * k {
                    break;
                }
            }
            r2 = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * r2
            };
        }
        // Branch-free compaction: every candidate is written, the cursor only moves past
        // those within the radius.
        self.sel.resize(self.d.len(), (0.0, 0));
        let mut n = 0;
        for (&v, &i) in self.d.iter().zip(&self.i) {
            if let Some(slot) = self.sel.get_mut(n) {
                *slot = (v, i);
            }
            n += (v <= hi) as usize;
        }
        self.sel.truncate(n);
        // Stable: equal distances keep the candidate order, as `TopK` does.
        self.sel.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.sel.truncate(k);
        self.nn.clear();
        self.nn.extend(self.sel.iter().map(|&(_, i)| i));
        let kth = self.sel.last().map(|&(v, _)| v)?;
        *guess = kth * 1.5;
        Some(kth)
    }
}

/// What the grid can say about a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lookup {
    /// The exact nearest neighbour `(index, d²)`, which is within the asked radius.
    Found(u32, f32),
    /// Provably no point within the asked radius.
    None,
    /// Not decidable from the block around the query: ask the k-d tree.
    Unknown,
}

/// Points bucketed by cell, each cell's points stored contiguously (CSR) as separate x, y, z
/// arrays, so a cell's distances are computed in one loop the compiler vectorises.
pub struct NnGrid {
    edge: f64,
    inv: f64,
    cell_of_key: KeyMap<u32>,
    /// Cell coordinates per cell id.
    coords: Vec<[i64; 3]>,
    start: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    idx: Vec<u32>,
}

/// Distances are computed this many at a time into a stack buffer.
const BATCH: usize = 32;

impl NnGrid {
    /// `None` when some point lies outside the key range (the tree then answers everything).
    pub fn new(points: &[Point], edge: f64) -> Option<Self> {
        if !(edge.is_finite() && edge > 0.0) {
            return None;
        }
        let inv = 1.0 / edge;
        let mut cell_of_key: KeyMap<u32> = KeyMap::default();
        cell_of_key.reserve(points.len() / 2);
        let mut counts: Vec<u32> = Vec::new();
        let mut coords: Vec<[i64; 3]> = Vec::new();
        let mut cell_idx = Vec::with_capacity(points.len());
        for p in points {
            let c = cell_of(p, inv)?;
            let id = *cell_of_key.entry(pack(c)).or_insert_with(|| {
                counts.push(0);
                coords.push(c);
                (counts.len() - 1) as u32
            });
            counts[id as usize] += 1;
            cell_idx.push(id);
        }
        // Counting sort keeps the input order inside a cell.
        let mut start = Vec::with_capacity(counts.len() + 1);
        let mut acc = 0u32;
        start.push(0);
        for c in &counts {
            acc += c;
            start.push(acc);
        }
        let mut fill: Vec<u32> = start[..counts.len()].to_vec();
        let mut xyz = [
            vec![0f32; points.len()],
            vec![0f32; points.len()],
            vec![0f32; points.len()],
        ];
        let mut idx = vec![0u32; points.len()];
        for (i, (&id, p)) in cell_idx.iter().zip(points).enumerate() {
            let slot = fill[id as usize] as usize;
            for (axis, v) in xyz.iter_mut().zip(p) {
                axis[slot] = *v;
            }
            idx[slot] = i as u32;
            fill[id as usize] += 1;
        }
        let [xs, ys, zs] = xyz;
        Some(NnGrid {
            edge,
            inv,
            cell_of_key,
            coords,
            start,
            xs,
            ys,
            zs,
            idx,
        })
    }

    pub fn edge(&self) -> f64 {
        self.edge
    }

    /// Squared gaps from `q` to the lower / upper face of its cell per axis (a neighbour at
    /// offset (dx, dy, dz) is at least sqrt(g[0][dx+1] + g[1][dy+1] + g[2][dz+1]) away), and
    /// the squared radius of the ball around `q` that lies inside the cell's 3×3×3 block.
    #[inline]
    fn gaps(&self, q: &Point, c: [i64; 3]) -> ([[f32; 3]; 3], f32) {
        let mut gap = [[0f32; 3]; 3];
        let mut m = f64::INFINITY;
        for a in 0..3 {
            let lo = c[a] as f64 * self.edge;
            let f = (q[a] as f64 - lo).clamp(0.0, self.edge);
            let u = self.edge - f;
            m = m.min(f).min(u);
            // Shrunk a little so f32 rounding can only make us visit more cells, never fewer.
            gap[a] = [
                (f * f * (1.0 - 1e-5)) as f32,
                0.0,
                (u * u * (1.0 - 1e-5)) as f32,
            ];
        }
        let sure = ((self.edge + m) * (self.edge + m) * (1.0 - 1e-5)) as f32;
        (gap, sure)
    }

    /// [`Self::gaps`]'s second value alone: the squared radius of the ball around `q` that
    /// lies inside its cell's 3×3×3 block.
    #[inline]
    fn sure_radius2(&self, q: &Point, c: [i64; 3]) -> f32 {
        let mut m = f64::INFINITY;
        for a in 0..3 {
            let f = (q[a] as f64 - c[a] as f64 * self.edge).clamp(0.0, self.edge);
            m = m.min(f).min(self.edge - f);
        }
        ((self.edge + m) * (self.edge + m) * (1.0 - 1e-5)) as f32
    }

    /// The exact `k` nearest points to `q` (indices, any order) into `out`, or `false` when the
    /// block around `q` cannot prove them (the caller asks the tree). Cells are visited nearest
    /// first and skipped once their nearest face is beyond the current k-th distance.
    pub fn knn(&self, q: &Point, top: &mut TopK) -> bool {
        top.clear();
        let Some(c) = cell_of(q, self.inv) else {
            return false;
        };
        let (gap, sure) = self.gaps(q, c);
        for &[dx, dy, dz] in NEIGHBOURS.iter() {
            let lb = gap[0][dx] + gap[1][dy] + gap[2][dz];
            if lb >= top.worst() {
                continue;
            }
            let key = pack([
                c[0] + dx as i64 - 1,
                c[1] + dy as i64 - 1,
                c[2] + dz as i64 - 1,
            ]);
            let mut d = [0f32; BATCH];
            let (mut a, b) = self.cell(key);
            while a < b {
                let n = self.distances(a, (b - a).min(BATCH), q, &mut d);
                for (&dj, &i) in d[..n].iter().zip(&self.idx[a..a + n]) {
                    top.push(dj, i);
                }
                a += n;
            }
        }
        top.is_full() && top.worst() <= sure
    }

    /// For every stored point (in input order), `f(index, neighbours)` with the exact `k`
    /// nearest stored points (itself included; ascending distance, ties in [`Self::knn`]'s
    /// order, so the same list), or `None` where the 3×3×3 block around its cell cannot prove
    /// them (the caller asks the tree). Works cell by cell: a block's candidates are gathered
    /// once for all the points of its cell, and each query's distances to them are computed in
    /// one vectorised pass instead of a per-candidate insertion into a sorted list.
    pub fn self_knn<T: Send>(
        &self,
        k: usize,
        f: impl Fn(usize, Option<&[u32]>) -> T + Sync,
    ) -> Vec<T> {
        let k = k.max(1);
        let per_cell: Vec<Vec<(u32, T)>> = (0..self.coords.len())
            .into_par_iter()
            .with_min_len(8)
            .map_init(Block::default, |b, id| self.cell_knn(id, k, b, &f))
            .collect();
        let mut out: Vec<Option<T>> = (0..self.idx.len()).map(|_| None).collect();
        for (i, t) in per_cell.into_iter().flatten() {
            if let Some(o) = out.get_mut(i as usize) {
                *o = Some(t);
            }
        }
        out.into_iter()
            .enumerate()
            .map(|(i, t)| t.unwrap_or_else(|| f(i, None)))
            .collect()
    }

    fn cell_knn<T>(
        &self,
        id: usize,
        k: usize,
        b: &mut Block,
        f: &impl Fn(usize, Option<&[u32]>) -> T,
    ) -> Vec<(u32, T)> {
        let c = self.coords[id];
        b.x.clear();
        b.y.clear();
        b.z.clear();
        b.i.clear();
        // The same visiting order as `knn`, so ties resolve the same way.
        for &[dx, dy, dz] in NEIGHBOURS.iter() {
            let key = pack([
                c[0] + dx as i64 - 1,
                c[1] + dy as i64 - 1,
                c[2] + dz as i64 - 1,
            ]);
            let (a, e) = self.cell(key);
            b.x.extend_from_slice(&self.xs[a..e]);
            b.y.extend_from_slice(&self.ys[a..e]);
            b.z.extend_from_slice(&self.zs[a..e]);
            b.i.extend_from_slice(&self.idx[a..e]);
        }
        let (a, e) = (self.start[id] as usize, self.start[id + 1] as usize);
        // A first guess of the k-th squared distance; each query starts from its predecessor's.
        let mut guess = (self.edge * self.edge * 0.25) as f32;
        let mut out = Vec::with_capacity(e - a);
        for slot in a..e {
            let q = [self.xs[slot], self.ys[slot], self.zs[slot]];
            let sure = self.sure_radius2(&q, c);
            b.d.resize(b.x.len(), 0.0);
            sq_distances(&b.x, &b.y, &b.z, &q, &mut b.d);
            let found = b.select(k, &mut guess).filter(|&kth| kth <= sure);
            let i = self.idx[slot];
            out.push((i, f(i as usize, found.map(|_| &b.nn[..]))));
        }
        out
    }

    /// The slot range of one cell's points (empty for an empty cell).
    #[inline]
    fn cell(&self, key: u64) -> (usize, usize) {
        let Some(&id) = self.cell_of_key.get(&key) else {
            return (0, 0);
        };
        (
            self.start[id as usize] as usize,
            self.start[id as usize + 1] as usize,
        )
    }

    /// Squared distances from `q` to the `n ≤ BATCH` points from slot `a` into `out`; returns
    /// `n`.
    #[inline(always)]
    fn distances(&self, a: usize, n: usize, q: &Point, out: &mut [f32; BATCH]) -> usize {
        let r = a..a + n;
        sq_distances(
            &self.xs[r.clone()],
            &self.ys[r.clone()],
            &self.zs[r],
            q,
            out,
        );
        n
    }

    #[inline]
    fn scan(&self, key: u64, q: &Point, best: &mut (f32, u32)) {
        let mut d = [0f32; BATCH];
        let (mut a, b) = self.cell(key);
        while a < b {
            let n = self.distances(a, (b - a).min(BATCH), q, &mut d);
            for (&dj, &i) in d[..n].iter().zip(&self.idx[a..a + n]) {
                if dj < best.0 {
                    *best = (dj, i);
                }
            }
            a += n;
        }
    }

    /// The nearest point to `q` if it lies within `sqrt(max_d2)`.
    pub fn nearest_within(&self, q: &Point, max_d2: f32) -> Lookup {
        let Some(c) = cell_of(q, self.inv) else {
            return Lookup::Unknown;
        };
        let (gap, sure) = self.gaps(q, c);
        let mut best = (f32::INFINITY, u32::MAX);
        self.scan(pack(c), q, &mut best);
        // Per axis, the offsets whose face is nearer than the best so far: a neighbour can
        // only beat it if each of its axis gaps does, so the usual 0–3 candidates are visited
        // (in the same order as all 26 would be, so ties resolve the same way).
        let lim = best.0.min(max_d2);
        let mut offs = [[1usize; 3]; 3];
        let mut len = [0usize; 3];
        for ((g, off), n) in gap.iter().zip(&mut offs).zip(&mut len) {
            for (o, &go) in g.iter().enumerate() {
                if o == 1 || go < lim {
                    off[*n] = o;
                    *n += 1;
                }
            }
        }
        for &dx in &offs[0][..len[0]] {
            for &dy in &offs[1][..len[1]] {
                for &dz in &offs[2][..len[2]] {
                    if dx == 1 && dy == 1 && dz == 1 {
                        continue;
                    }
                    let lb = gap[0][dx] + gap[1][dy] + gap[2][dz];
                    if lb < best.0.min(max_d2) {
                        let key = pack([
                            c[0] + dx as i64 - 1,
                            c[1] + dy as i64 - 1,
                            c[2] + dz as i64 - 1,
                        ]);
                        self.scan(key, q, &mut best);
                    }
                }
            }
        }
        // Everything outside the block is at least one edge plus the nearest face away.
        if best.0 <= sure {
            if best.0 <= max_d2 {
                Lookup::Found(best.1, best.0)
            } else {
                Lookup::None
            }
        } else if max_d2 < sure {
            // Any point within the radius would lie inside the block, and there is none.
            Lookup::None
        } else {
            Lookup::Unknown
        }
    }
}

#[cfg(test)]
mod tests;
