//! Exact nearest-neighbour lookup on a voxel hash, for GICP's correspondence search.
//!
//! GICP queries the target once per source point and outer iteration, at points that lie within
//! a few centimetres of the target's surfaces once the alignment is close. Such a query is
//! answered from the query's own cell and the few neighbouring cells whose nearest face is
//! closer than the best point found so far (typically 1–4 hash lookups), which is cheaper than
//! descending a k-d tree. A query whose answer cannot be proven from the 3×3×3 block around it
//! (its nearest point is farther than the block's guaranteed radius) is left to the tree, so
//! results are always the exact nearest neighbour.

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

/// Squared distance, summed in the same order everywhere so results stay bit-identical.
#[inline(always)]
fn dist2(p: &Point, q: &Point) -> f32 {
    (p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) + (p[2] - q[2]) * (p[2] - q[2])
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

/// Points bucketed by cell, each cell's points stored contiguously (CSR).
pub struct NnGrid {
    edge: f64,
    inv: f64,
    cell_of_key: KeyMap<u32>,
    start: Vec<u32>,
    pts: Vec<Point>,
    idx: Vec<u32>,
}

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
        let mut cell_idx = Vec::with_capacity(points.len());
        for p in points {
            let c = cell_of(p, inv)?;
            let id = *cell_of_key.entry(pack(c)).or_insert_with(|| {
                counts.push(0);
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
        let mut pts = vec![[0f32; 3]; points.len()];
        let mut idx = vec![0u32; points.len()];
        for (i, (&id, p)) in cell_idx.iter().zip(points).enumerate() {
            let slot = fill[id as usize] as usize;
            pts[slot] = *p;
            idx[slot] = i as u32;
            fill[id as usize] += 1;
        }
        Some(NnGrid {
            edge,
            inv,
            cell_of_key,
            start,
            pts,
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
            let (pts, idx) = self.cell(key);
            for (p, &i) in pts.iter().zip(idx) {
                top.push(dist2(p, q), i);
            }
        }
        top.is_full() && top.worst() <= sure
    }

    /// The points of one cell and their indices in the input (empty for an empty cell).
    #[inline]
    fn cell(&self, key: u64) -> (&[Point], &[u32]) {
        let Some(&id) = self.cell_of_key.get(&key) else {
            return (&[], &[]);
        };
        let (a, b) = (
            self.start[id as usize] as usize,
            self.start[id as usize + 1] as usize,
        );
        (&self.pts[a..b], &self.idx[a..b])
    }

    #[inline]
    fn scan(&self, key: u64, q: &Point, best: &mut (f32, u32)) {
        let (pts, idx) = self.cell(key);
        for (p, &i) in pts.iter().zip(idx) {
            let d = dist2(p, q);
            if d < best.0 {
                *best = (d, i);
            }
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
        for dx in 0..3 {
            for dy in 0..3 {
                for dz in 0..3 {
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
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force_or_defers() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        // Two planes and a cluster, like a voxelised room corner.
        let mut pts = Vec::new();
        for _ in 0..2000 {
            let (u, v) = (rnd() * 4.0, rnd() * 3.0);
            pts.push([u, v, 0.0]);
            pts.push([u, 0.0, v]);
        }
        for _ in 0..200 {
            pts.push([2.0 + rnd() * 0.3, 1.0 + rnd() * 0.3, 1.0 + rnd() * 0.3]);
        }
        let g = NnGrid::new(&pts, 0.3).unwrap();
        let (mut found, mut unknown) = (0, 0);
        for _ in 0..3000 {
            let q = [rnd() * 5.0 - 0.5, rnd() * 4.0 - 0.5, rnd() * 1.0 - 0.3];
            for max_d in [0.05f32, 0.5, 2.0] {
                let max_d2 = max_d * max_d;
                let (bd, _) = pts
                    .iter()
                    .enumerate()
                    .map(|(i, p)| {
                        let d =
                            (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                        (d, i)
                    })
                    .fold((f32::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
                match g.nearest_within(&q, max_d2) {
                    Lookup::Found(i, d) => {
                        found += 1;
                        assert!(d <= max_d2);
                        assert_eq!(d, bd, "query {q:?}: grid {i} at {d}, brute force {bd}");
                    }
                    Lookup::None => assert!(bd > max_d2, "query {q:?}: missed a point at {bd}"),
                    Lookup::Unknown => unknown += 1,
                }
            }
        }
        assert!(
            found > 1000 && unknown < 3000,
            "{found} found, {unknown} deferred"
        );
    }

    #[test]
    fn far_points_disable_the_grid() {
        assert!(NnGrid::new(&[[0.0, 0.0, 0.0], [1e9, 0.0, 0.0]], 0.5).is_none());
        assert!(NnGrid::new(&[[0.0, 0.0, 0.0]], 0.0).is_none());
    }
}
