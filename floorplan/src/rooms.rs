//! Room segmentation and door openings on the free mask.
//!
//! Morphological segmentation as ipa_room_segmentation does it, on a distance transform instead
//! of repeated erosions (eroding by r cells keeps the cells farther than r from any non-free
//! cell): raise r one cell at a time and follow how the eroded free space falls apart; each
//! part that shrinks away without splitting into two large parts is a room. Rooms then
//! grow back over the free space breadth first, and free space reached by no room becomes a room
//! of its own when large enough. Doors are the stretches where two rooms meet.

use ogm::regions::{components, neighbours4};

/// Room segmentation parameters, in m².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoomParams {
    /// Smallest eroded area that counts as a room (ipa_room_segmentation's lower bound).
    pub min_area_m2: f64,
}

/// Chamfer 3-4 distance to the nearest non-free cell (or the grid's edge), in thirds of a cell.
pub fn distance_transform(mask: &[u32], w: usize, h: usize) -> Vec<u32> {
    const INF: u32 = u32::MAX / 2;
    let mut d: Vec<u32> = mask.iter().map(|&m| if m != 0 { INF } else { 0 }).collect();
    let at = |d: &[u32], x: i64, y: i64| -> u32 {
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            0
        } else {
            d[y as usize * w + x as usize]
        }
    };
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let i = y as usize * w + x as usize;
            if d[i] == 0 {
                continue;
            }
            let v = (at(&d, x - 1, y) + 3)
                .min(at(&d, x, y - 1) + 3)
                .min(at(&d, x - 1, y - 1) + 4)
                .min(at(&d, x + 1, y - 1) + 4);
            d[i] = d[i].min(v);
        }
    }
    for y in (0..h as i64).rev() {
        for x in (0..w as i64).rev() {
            let i = y as usize * w + x as usize;
            if d[i] == 0 {
                continue;
            }
            let v = (at(&d, x + 1, y) + 3)
                .min(at(&d, x, y + 1) + 3)
                .min(at(&d, x + 1, y + 1) + 4)
                .min(at(&d, x - 1, y + 1) + 4);
            d[i] = d[i].min(v);
        }
    }
    d
}

/// A room label per cell (0: not free, or in no room), and the number of rooms.
///
/// The eroded components form a tree as r grows; its leaves of at least `min_area_m2` are the
/// rooms (a component that splits into two large parts is not a room yet; one that only shrinks
/// below the minimum is). This separates small rooms that a fixed upper area bound would
/// record together. The tree is built bottom up in one pass (union–find, adding cells from the
/// deepest level out), so the cost does not grow with the number of levels.
pub fn segment(mask: &[u32], w: usize, h: usize, res: f64, p: &RoomParams) -> (Vec<u32>, u32) {
    let dist = distance_transform(mask, w, h);
    let min_cells = ((p.min_area_m2 / (res * res)).ceil() as usize).max(1);
    // Cell i survives erosion by r cells (dist > 3r) for r ≤ level(i).
    let level = |i: usize| (dist[i] - 1) / 3;
    let free: Vec<usize> = (0..mask.len())
        .filter(|&i| mask[i] != 0 && dist[i] > 0)
        .collect();
    let top = free.iter().map(|&i| level(i)).max().unwrap_or(0) as usize;
    let mut by_level: Vec<Vec<usize>> = vec![Vec::new(); top + 1];
    for &i in &free {
        by_level[level(i) as usize].push(i);
    }
    let mut uf = UnionFind::new(mask.len());
    let mut added = vec![false; mask.len()];
    let mut leaves: Vec<(u32, usize)> = Vec::new();
    let mut touched = Vec::new();
    for r in (0..=top).rev() {
        touched.clear();
        for &i in &by_level[r] {
            added[i] = true;
            uf.size[i] = 1;
            touched.push(i);
            for j in neighbours4(i % w, i / w, w, h).into_iter().flatten() {
                if added[j] {
                    touched.push(uf.union(i, j));
                }
            }
        }
        for &t in &touched {
            let root = uf.find(t);
            if uf.stamp[root] == r as u32 + 1 {
                continue;
            }
            uf.stamp[root] = r as u32 + 1;
            let big = uf.size[root] >= min_cells;
            if big && !uf.big_child[root] {
                leaves.push((r as u32, root));
            }
            uf.big_child[root] |= big;
        }
    }
    let mut room = vec![0u32; mask.len()];
    let mut stack = Vec::new();
    for (k, &(r, seed)) in leaves.iter().enumerate() {
        let id = k as u32 + 1;
        room[seed] = id;
        stack.push(seed);
        while let Some(i) = stack.pop() {
            for j in neighbours4(i % w, i / w, w, h).into_iter().flatten() {
                if room[j] == 0 && mask[j] != 0 && dist[j] > 0 && level(j) >= r {
                    room[j] = id;
                    stack.push(j);
                }
            }
        }
    }
    let mut rooms = leaves.len() as u32;
    grow(mask, w, h, &mut room);
    rooms = leftover_rooms(mask, w, h, &mut room, rooms, min_cells);
    (room, rooms)
}

/// Union–find over cells with each root's size, whether it holds a component that was large at
/// a deeper level, and the last level it was looked at (+1).
struct UnionFind {
    parent: Vec<u32>,
    size: Vec<usize>,
    big_child: Vec<bool>,
    stamp: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n as u32).collect(),
            size: vec![0; n],
            big_child: vec![false; n],
            stamp: vec![0; n],
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] as usize != i {
            let g = self.parent[self.parent[i] as usize];
            self.parent[i] = g;
            i = g as usize;
        }
        i
    }

    /// Join the sets of `a` and `b`; the root.
    fn union(&mut self, a: usize, b: usize) -> usize {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return ra;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra as u32;
        self.size[ra] += self.size[rb];
        self.big_child[ra] |= self.big_child[rb];
        self.stamp[ra] = self.stamp[ra].max(self.stamp[rb]);
        ra
    }
}

/// Breadth-first growth of the room seeds over the free mask (4-connected).
fn grow(mask: &[u32], w: usize, h: usize, room: &mut [u32]) {
    let mut queue: std::collections::VecDeque<usize> =
        (0..room.len()).filter(|&i| room[i] != 0).collect();
    while let Some(i) = queue.pop_front() {
        for j in neighbours4(i % w, i / w, w, h).into_iter().flatten() {
            if mask[j] != 0 && room[j] == 0 {
                room[j] = room[i];
                queue.push_back(j);
            }
        }
    }
}

/// Free components no room reached become rooms when they hold at least `min_cells`.
fn leftover_rooms(
    mask: &[u32],
    w: usize,
    h: usize,
    room: &mut [u32],
    mut rooms: u32,
    min_cells: usize,
) -> u32 {
    let rest: Vec<bool> = (0..mask.len())
        .map(|i| mask[i] != 0 && room[i] == 0)
        .collect();
    let (labels, sizes, _) = components(&rest, w, h);
    let mut new_id = vec![0u32; sizes.len()];
    for (l, &n) in sizes.iter().enumerate().skip(1) {
        if n >= min_cells.max(1) {
            rooms += 1;
            new_id[l] = rooms;
        }
    }
    for (i, &l) in labels.iter().enumerate() {
        if l != 0 {
            room[i] = new_id[l as usize];
        }
    }
    rooms
}

/// A door opening between two rooms, in cell units.
#[derive(Clone, Debug, PartialEq)]
pub struct Opening {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub rooms: (u32, u32),
}

/// Where two rooms meet: the unit edges between their cells, grouped per pair of rooms into
/// connected stretches, each spanned by a segment along its principal axis.
pub fn openings(room: &[u32], w: usize, h: usize) -> Vec<Opening> {
    // Edge midpoints between cells of different rooms, keyed by the (smaller, larger) pair.
    let mut by_pair: std::collections::BTreeMap<(u32, u32), Vec<[f64; 2]>> = Default::default();
    for y in 0..h {
        for x in 0..w {
            let a = room[y * w + x];
            if a == 0 {
                continue;
            }
            let right =
                (x + 1 < w).then(|| (room[y * w + x + 1], [x as f64 + 1.0, y as f64 + 0.5]));
            let up = (y + 1 < h).then(|| (room[(y + 1) * w + x], [x as f64 + 0.5, y as f64 + 1.0]));
            for (b, m) in [right, up].into_iter().flatten() {
                if b != 0 && b != a {
                    by_pair.entry((a.min(b), a.max(b))).or_default().push(m);
                }
            }
        }
    }
    let mut out = Vec::new();
    for (pair, pts) in by_pair {
        for group in cluster(&pts, 1.5) {
            if let Some((a, b)) = span(&group) {
                out.push(Opening { a, b, rooms: pair });
            }
        }
    }
    out
}

/// Single-linkage clusters of points within `eps` (the point sets here are short).
fn cluster(pts: &[[f64; 2]], eps: f64) -> Vec<Vec<[f64; 2]>> {
    let mut group = vec![usize::MAX; pts.len()];
    let mut out = Vec::new();
    for s in 0..pts.len() {
        if group[s] != usize::MAX {
            continue;
        }
        let id = out.len();
        let mut members = vec![s];
        group[s] = id;
        let mut k = 0;
        while k < members.len() {
            let p = pts[members[k]];
            for j in 0..pts.len() {
                if group[j] == usize::MAX && crate::segments::dist(p, pts[j]) <= eps {
                    group[j] = id;
                    members.push(j);
                }
            }
            k += 1;
        }
        out.push(members.into_iter().map(|i| pts[i]).collect());
    }
    out
}

/// The segment spanning points along their principal axis, extended half a cell each way.
fn span(pts: &[[f64; 2]]) -> Option<([f64; 2], [f64; 2])> {
    let n = pts.len() as f64;
    if pts.is_empty() {
        return None;
    }
    let (cx, cy) = (
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    );
    let (mut xx, mut yy, mut xy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        xx += dx * dx;
        yy += dy * dy;
        xy += dx * dy;
    }
    let th = 0.5 * (2.0 * xy).atan2(xx - yy);
    let d = [th.cos(), th.sin()];
    let ts = pts.iter().map(|p| (p[0] - cx) * d[0] + (p[1] - cy) * d[1]);
    let (lo, hi) = ts.fold((f64::MAX, f64::MIN), |(lo, hi), t| (lo.min(t), hi.max(t)));
    let (lo, hi) = (lo - 0.5, hi + 0.5);
    Some((
        [cx + lo * d[0], cy + lo * d[1]],
        [cx + hi * d[0], cy + hi * d[1]],
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 40 × 40 rooms joined by a 16-cell doorway in a 2-cell wall.
    fn two_rooms() -> (Vec<u32>, usize, usize) {
        let (w, h) = (84, 42);
        let mut m = vec![0u32; w * h];
        for y in 1..41 {
            for x in 1..83 {
                let wall = (41..43).contains(&x) && !(13..29).contains(&y);
                m[y * w + x] = u32::from(!wall);
            }
        }
        (m, w, h)
    }

    #[test]
    fn doorway_splits_two_rooms_with_one_opening() {
        let (m, w, h) = two_rooms();
        let p = RoomParams { min_area_m2: 0.5 };
        let (room, n) = segment(&m, w, h, 0.05, &p);
        assert_eq!(n, 2);
        assert_ne!(room[20 * w + 10], room[20 * w + 70]);
        let doors = openings(&room, w, h);
        assert_eq!(doors.len(), 1);
        let len = crate::segments::dist(doors[0].a, doors[0].b);
        assert!((len - 16.0).abs() <= 2.0, "door {len} cells");
    }
}
