//! Boundary extraction: a label image's regions as closed rings along cell edges (crack
//! following), each edge tagged with the class of the cell beyond it.
//!
//! Vertices are lattice points in cell units (cell `(x, y)` spans `[x, x+1] × [y, y+1]`). A
//! region is traced with itself on the left, so outer rings run counter-clockwise (positive
//! area, y up) and holes clockwise. Where two cells of a region touch only at a corner the
//! tracer turns left, keeping regions 4-connected: a diagonal line of wall cells is a wall.

use ogm::regions::components;
use ogm::{Cell, TrinaryGrid};

/// What lies beyond a boundary edge of free space.
pub const BEYOND_WALL: u8 = 1;
/// Unknown cells, the map's edge, or free specks too small to keep.
pub const BEYOND_OPEN: u8 = 0;

/// One closed boundary: `verts[i] → verts[i+1]` (cyclic) is a straight run of unit edges
/// whose cells beyond all have class `classes[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Ring {
    pub label: u32,
    pub verts: Vec<[i32; 2]>,
    pub classes: Vec<u8>,
}

impl Ring {
    /// Shoelace area in cells² (positive: outer ring, negative: hole).
    pub fn signed_area(&self) -> f64 {
        let n = self.verts.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.verts[i], self.verts[(i + 1) % n]);
                a[0] as f64 * b[1] as f64 - b[0] as f64 * a[1] as f64
            })
            .sum::<f64>()
            / 2.0
    }
}

/// The free cells to vectorise: free specks under `min_free_cells` dropped, enclosed non-free
/// specks under `max_hole_cells` filled (noise, not pillars). 1 = free, 0 = not.
pub fn free_mask(grid: &TrinaryGrid, min_free_cells: usize, max_hole_cells: usize) -> Vec<u32> {
    let (w, h) = (grid.width(), grid.height());
    let free: Vec<bool> = grid.data().iter().map(|c| *c == Cell::Free).collect();
    let (labels, sizes, _) = components(&free, w, h);
    let kept: Vec<bool> = labels
        .iter()
        .map(|&l| l != 0 && sizes[l as usize] >= min_free_cells)
        .collect();
    let holes: Vec<bool> = kept.iter().map(|k| !k).collect();
    let (hl, hs, hb) = components(&holes, w, h);
    hl.iter()
        .zip(&kept)
        .map(|(&l, &k)| {
            let filled = l != 0 && !hb[l as usize] && hs[l as usize] <= max_hole_cells;
            u32::from(k || filled)
        })
        .collect()
}

/// Unit step of each direction: 0 +x, 1 +y, 2 −x, 3 −y.
const STEP: [[i32; 2]; 4] = [[1, 0], [0, 1], [-1, 0], [0, -1]];

/// Cells left and right of the unit edge leaving lattice point `v` in direction `d`.
fn sides(v: [i32; 2], d: usize) -> ([i32; 2], [i32; 2]) {
    let [x, y] = v;
    match d {
        0 => ([x, y], [x, y - 1]),
        1 => ([x - 1, y], [x, y]),
        2 => ([x - 1, y - 1], [x - 1, y]),
        _ => ([x, y - 1], [x - 1, y - 1]),
    }
}

struct Tracer<'a> {
    labels: &'a [u32],
    w: i32,
    h: i32,
    /// One bit per (lattice point, direction): edge already traced.
    used: Vec<u8>,
}

impl Tracer<'_> {
    fn cell(&self, c: [i32; 2]) -> Option<usize> {
        (c[0] >= 0 && c[1] >= 0 && c[0] < self.w && c[1] < self.h)
            .then(|| (c[1] * self.w + c[0]) as usize)
    }

    fn label(&self, c: [i32; 2]) -> u32 {
        self.cell(c).map_or(0, |i| self.labels[i])
    }

    /// The edge `(v, d)` bounds region `label` (on its left).
    fn is_edge(&self, v: [i32; 2], d: usize, label: u32) -> bool {
        let (l, r) = sides(v, d);
        self.label(l) == label && self.label(r) != label
    }

    fn slot(&self, v: [i32; 2]) -> usize {
        (v[1] * (self.w + 1) + v[0]) as usize
    }

    /// Follow the ring through edge `(v0, d0)`: every unit edge's start point, direction and
    /// the cell beyond it.
    fn follow(
        &mut self,
        v0: [i32; 2],
        d0: usize,
        label: u32,
    ) -> Vec<([i32; 2], usize, Option<usize>)> {
        let (mut v, mut d) = (v0, d0);
        let mut out = Vec::new();
        loop {
            let s = self.slot(v);
            self.used[s] |= 1 << d;
            out.push((v, d, self.cell(sides(v, d).1)));
            let n = [v[0] + STEP[d][0], v[1] + STEP[d][1]];
            let next = [(d + 1) % 4, d, (d + 3) % 4]
                .into_iter()
                .find(|&nd| self.is_edge(n, nd, label));
            match next {
                Some(nd) if (n, nd) != (v0, d0) => (v, d) = (n, nd),
                _ => return out,
            }
        }
    }
}

/// Trace every region of `labels` (0 = background) into rings; `class` tags each edge by the
/// cell beyond it (`None`: outside the grid).
pub fn trace(labels: &[u32], w: usize, h: usize, class: impl Fn(Option<usize>) -> u8) -> Vec<Ring> {
    let mut t = Tracer {
        labels,
        w: w as i32,
        h: h as i32,
        used: vec![0u8; (w + 1) * (h + 1)],
    };
    let mut rings = Vec::new();
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let label = t.label([x, y]);
            if label == 0 {
                continue;
            }
            // The bottom edge (direction +x from the cell's lower-left corner) and the top edge
            // (−x from its upper-right corner) between them meet every ring of the region.
            for (v, d) in [([x, y], 0), ([x + 1, y + 1], 2)] {
                let s = t.slot(v);
                if t.used[s] & (1 << d) == 0 && t.is_edge(v, d, label) {
                    let edges = t.follow(v, d, label);
                    rings.push(compress(label, &edges, &class));
                }
            }
        }
    }
    rings
}

/// Unit edges → runs of one direction and one class.
fn compress(
    label: u32,
    edges: &[([i32; 2], usize, Option<usize>)],
    class: &impl Fn(Option<usize>) -> u8,
) -> Ring {
    let tagged: Vec<([i32; 2], usize, u8)> =
        edges.iter().map(|&(v, d, c)| (v, d, class(c))).collect();
    let n = tagged.len();
    let key = |i: usize| (tagged[i % n].1, tagged[i % n].2);
    // Start at a run boundary so that no run wraps around the end.
    let start = (0..n).find(|&i| key(i) != key(i + n - 1)).unwrap_or(0);
    let (mut verts, mut classes) = (Vec::new(), Vec::new());
    for k in 0..n {
        let i = (start + k) % n;
        if k == 0 || key(i) != key(i + n - 1) {
            verts.push(tagged[i].0);
            classes.push(tagged[i].2);
        }
    }
    Ring {
        label,
        verts,
        classes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_region_traces_one_ccw_ring_and_a_hole() {
        // 4 × 4 region with a 1-cell hole at (1, 1), inside a 6 × 6 grid.
        let (w, h) = (6, 6);
        let mut labels = vec![0u32; w * h];
        for y in 1..5 {
            for x in 1..5 {
                labels[y * w + x] = 1;
            }
        }
        labels[2 * w + 2] = 0;
        let rings = trace(&labels, w, h, |_| 0);
        assert_eq!(rings.len(), 2);
        let outer = rings.iter().find(|r| r.signed_area() > 0.0).unwrap();
        assert_eq!(outer.signed_area(), 16.0);
        assert_eq!(outer.verts.len(), 4);
        let hole = rings.iter().find(|r| r.signed_area() < 0.0).unwrap();
        assert_eq!(hole.signed_area(), -1.0);
    }

    #[test]
    fn diagonal_touch_gives_two_regions() {
        let (w, h) = (2, 2);
        let labels = vec![1, 0, 0, 1];
        let rings = trace(&labels, w, h, |_| 0);
        assert_eq!(rings.len(), 2);
        assert!(rings.iter().all(|r| r.signed_area() == 1.0));
    }
}
