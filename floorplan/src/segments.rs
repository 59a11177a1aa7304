//! Straight pieces fitted to boundary rings, in cell units.
//!
//! A ring is cut where the class beyond it changes (wall / open) and each run is split further
//! by Douglas–Peucker on its lattice vertices. Each piece gets a total-least-squares line fitted
//! to the boundary as a curve (every unit edge weighs the same, so a staircase gives its mid
//! line), consecutive pieces that are one line are merged, and pieces near the map's dominant
//! direction (or its perpendicular) are snapped to it when most of the boundary is; others keep
//! their own angle, so slanted walls stay slanted. Corners are the intersections of consecutive
//! lines.

use crate::walls::{BEYOND_OPEN, BEYOND_WALL, Ring};

/// A line through `c` with unit direction `d`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub c: [f64; 2],
    pub d: [f64; 2],
}

impl Line {
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        ((p[0] - self.c[0]) * self.d[1] - (p[1] - self.c[1]) * self.d[0]).abs()
    }

    pub fn project(&self, p: [f64; 2]) -> [f64; 2] {
        let t = (p[0] - self.c[0]) * self.d[0] + (p[1] - self.c[1]) * self.d[1];
        [self.c[0] + t * self.d[0], self.c[1] + t * self.d[1]]
    }

    /// Direction angle in [0, π).
    pub fn angle(&self) -> f64 {
        self.d[1].atan2(self.d[0]).rem_euclid(std::f64::consts::PI)
    }
}

/// One straight stretch of a ring: its boundary points (ends shared with the neighbours), the
/// class beyond it, and its fitted line.
#[derive(Clone, Debug)]
pub struct Piece {
    pub pts: Vec<[f64; 2]>,
    pub class: u8,
    pub line: Line,
}

impl Piece {
    fn length(&self) -> f64 {
        polyline_length(&self.pts)
    }

    /// Distance between the ends (a staircase's polyline is longer than the wall it draws).
    fn chord(&self) -> f64 {
        dist(self.pts[0], self.pts[self.pts.len() - 1])
    }
}

/// A fitted closed outline: edge `i` runs `verts[i] → verts[i+1]` (cyclic) with class `classes[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Outline {
    pub verts: Vec<[f64; 2]>,
    pub classes: Vec<u8>,
}

/// Tuning of the fit, in cells and degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitParams {
    /// Douglas–Peucker tolerance on the lattice boundary.
    pub simplify: f64,
    /// Snap pieces within this many degrees of the dominant directions.
    pub snap_deg: f64,
    /// Merge consecutive pieces whose directions differ by less than this.
    pub merge_deg: f64,
    /// Openings between two walls up to this long become wall.
    pub gap: f64,
    /// Move every line this far away from the free side (negative: into it). 0 puts the
    /// boundary on the cell edges between free and non-free cells.
    pub offset: f64,
}

fn polyline_length(pts: &[[f64; 2]]) -> f64 {
    pts.windows(2).map(|w| dist(w[0], w[1])).sum()
}

pub fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Total least squares over a polyline taken as a uniform curve (exact segment moments).
pub fn fit_line(pts: &[[f64; 2]]) -> Option<Line> {
    let (mut l, mut mx, mut my, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for w in pts.windows(2) {
        let ([px, py], [qx, qy]) = (w[0], w[1]);
        let s = (qx - px).hypot(qy - py);
        l += s;
        mx += s * (px + qx) / 2.0;
        my += s * (py + qy) / 2.0;
        sxx += s * (px * px + px * qx + qx * qx) / 3.0;
        syy += s * (py * py + py * qy + qy * qy) / 3.0;
        sxy += s * (2.0 * px * py + px * qy + qx * py + 2.0 * qx * qy) / 6.0;
    }
    if l <= 1e-12 {
        return None;
    }
    let (cx, cy) = (mx / l, my / l);
    let (vxx, vyy, vxy) = (sxx / l - cx * cx, syy / l - cy * cy, sxy / l - cx * cy);
    let theta = 0.5 * (2.0 * vxy).atan2(vxx - vyy);
    // Orient along the polyline so that consecutive pieces keep the ring's direction.
    let (first, last) = (pts[0], pts[pts.len() - 1]);
    let mut d = [theta.cos(), theta.sin()];
    if (last[0] - first[0]) * d[0] + (last[1] - first[1]) * d[1] < 0.0 {
        d = [-d[0], -d[1]];
    }
    Some(Line { c: [cx, cy], d })
}

/// Douglas–Peucker on an open polyline: indices of the points kept (ends included).
fn douglas_peucker(pts: &[[f64; 2]], tol: f64) -> Vec<usize> {
    let mut keep = vec![false; pts.len()];
    if pts.is_empty() {
        return Vec::new();
    }
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (pa, pb) = (pts[a], pts[b]);
        let len = dist(pa, pb);
        let far = (a + 1..b)
            .map(|i| {
                let p = pts[i];
                let d = if len < 1e-12 {
                    dist(p, pa)
                } else {
                    ((p[0] - pa[0]) * (pb[1] - pa[1]) - (p[1] - pa[1]) * (pb[0] - pa[0])).abs()
                        / len
                };
                (i, d)
            })
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((i, d)) = far
            && d > tol
        {
            keep[i] = true;
            stack.push((a, i));
            stack.push((i, b));
        }
    }
    (0..pts.len()).filter(|&i| keep[i]).collect()
}

/// Breakpoints of an open run: Douglas–Peucker at twice `fine` (a slanted wall's staircase
/// stays one piece), then at `fine` inside each piece that is not one straight line (its
/// vertices stray more than [`MERGE_TOL`] from its fit: a wall stub, a pillar).
fn two_scale_breaks(run: &[[f64; 2]], fine: f64) -> Vec<usize> {
    let coarse = douglas_peucker(run, 2.0 * fine);
    let mut out = Vec::with_capacity(coarse.len());
    for w in coarse.windows(2) {
        let (a, b) = (w[0], w[1]);
        out.push(a);
        let piece = &run[a..=b];
        let straight =
            fit_line(piece).is_some_and(|l| piece.iter().all(|&q| l.distance(q) <= MERGE_TOL));
        if !straight {
            out.extend(
                douglas_peucker(piece, fine)
                    .into_iter()
                    .map(|j| a + j)
                    .filter(|&j| j != a && j != b),
            );
        }
    }
    if let Some(&last) = coarse.last() {
        out.push(last);
    }
    out
}

/// Cut a ring into straight pieces and fit each (before snapping).
pub fn fit_ring(ring: &Ring, p: &FitParams) -> Vec<Piece> {
    let n = ring.verts.len();
    if n < 3 {
        return Vec::new();
    }
    let v: Vec<[f64; 2]> = ring
        .verts
        .iter()
        .map(|q| [q[0] as f64, q[1] as f64])
        .collect();
    let mut fixed: Vec<usize> = (0..n)
        .filter(|&i| ring.classes[i] != ring.classes[(i + n - 1) % n])
        .collect();
    if fixed.is_empty() {
        let far = (0..n)
            .max_by(|&a, &b| dist(v[0], v[a]).total_cmp(&dist(v[0], v[b])))
            .unwrap_or(0);
        fixed = vec![0, far];
    }
    // Breakpoints: the fixed ones plus Douglas–Peucker's within each run between them.
    let mut breaks = Vec::new();
    for k in 0..fixed.len() {
        let a = fixed[k];
        let b = fixed[(k + 1) % fixed.len()];
        let len = (b + n - a) % n;
        let len = if len == 0 { n } else { len };
        let run: Vec<[f64; 2]> = (0..=len).map(|j| v[(a + j) % n]).collect();
        for j in two_scale_breaks(&run, p.simplify) {
            if j < len {
                breaks.push((a + j) % n);
            }
        }
    }
    let mut pieces = Vec::with_capacity(breaks.len());
    for k in 0..breaks.len() {
        let a = breaks[k];
        let b = breaks[(k + 1) % breaks.len()];
        let len = (b + n - a) % n;
        let len = if len == 0 { n } else { len };
        let pts: Vec<[f64; 2]> = (0..=len).map(|j| v[(a + j) % n]).collect();
        if let Some(line) = fit_line(&pts) {
            pieces.push(Piece {
                pts,
                class: ring.classes[a],
                line,
            });
        }
    }
    drop_spurs(merge_collinear(pieces, p))
}

/// Remove short pieces at a corner of two clearly different directions whose every point lies
/// on one of the two long lines meeting there: a few cells of staircase whose fitted direction
/// means nothing (the corner is where the long lines meet). The end faces of thin walls,
/// between two antiparallel faces, and jogs between parallel ones stay.
fn drop_spurs(mut pieces: Vec<Piece>) -> Vec<Piece> {
    const LONG: f64 = 4.0;
    let mut k = 0;
    while k < pieces.len() && pieces.len() > 3 {
        let n = pieces.len();
        let cur = &pieces[k];
        let prev = &pieces[(k + n - 1) % n];
        let chord = cur.chord();
        let next = (1..=3)
            .map(|s| &pieces[(k + s) % n])
            .find(|p| p.chord() >= LONG && p.chord() > chord);
        let spur = match next {
            Some(next) if chord <= 6.0 && prev.chord() >= LONG && prev.chord() > chord => {
                let turn = angle_between(&prev.line, &next.line).to_degrees();
                let on_lines = cur
                    .pts
                    .iter()
                    .all(|&q| prev.line.distance(q).min(next.line.distance(q)) <= 1.0);
                let same_class = prev.class == cur.class && cur.class == next.class;
                same_class && on_lines && (20.0..160.0).contains(&turn)
            }
            _ => false,
        };
        if spur {
            let tail = cur.pts[1..].to_vec();
            let pi = (k + n - 1) % n;
            pieces[pi].pts.extend(tail);
            pieces.remove(k);
            if pi > k {
                k = k.saturating_sub(1);
            }
            continue;
        }
        k += 1;
    }
    pieces
}

fn angle_between(a: &Line, b: &Line) -> f64 {
    let c = (a.d[0] * b.d[0] + a.d[1] * b.d[1]).clamp(-1.0, 1.0);
    c.acos()
}

/// Largest distance of a boundary vertex from its piece's line for two pieces to count as one
/// line: a digital straight line's lattice vertices lie within ±0.71 cell of its mid line.
const MERGE_TOL: f64 = 0.8;

/// Merge consecutive pieces of one class that are one straight line: directions within
/// `merge_deg` and a joint fit that keeps every vertex within [`MERGE_TOL`].
fn merge_collinear(mut pieces: Vec<Piece>, p: &FitParams) -> Vec<Piece> {
    let mut changed = true;
    while changed && pieces.len() > 3 {
        changed = false;
        let mut k = 0;
        while k < pieces.len() && pieces.len() > 3 {
            let j = (k + 1) % pieces.len();
            let (a, b) = (&pieces[k], &pieces[j]);
            let aligned = angle_between(&a.line, &b.line) < p.merge_deg.to_radians();
            if a.class == b.class && aligned {
                let mut pts = a.pts.clone();
                pts.extend_from_slice(&b.pts[1..]);
                if let Some(line) = fit_line(&pts)
                    && pts.iter().all(|&q| line.distance(q) <= MERGE_TOL)
                {
                    pieces[k] = Piece {
                        pts,
                        class: a.class,
                        line,
                    };
                    pieces.remove(j);
                    changed = true;
                    if j < k {
                        k -= 1;
                    }
                    continue;
                }
            }
            k += 1;
        }
    }
    pieces
}

/// The dominant wall direction in [0, π/2) and whether the walls are near-Manhattan (at least
/// half of the boundary length within `snap_deg` of it or its perpendicular).
pub fn dominant_direction(pieces: &[Piece], snap_deg: f64) -> Option<f64> {
    const BINS: usize = 90;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let mut hist = [0.0f64; BINS];
    let mut total = 0.0;
    for pc in pieces {
        let l = pc.length();
        let a = pc.line.angle().rem_euclid(half_pi);
        hist[((a / half_pi * BINS as f64) as usize).min(BINS - 1)] += l;
        total += l;
    }
    if total <= 0.0 {
        return None;
    }
    let smooth = |i: usize| (0..5).map(|k| hist[(i + BINS + k - 2) % BINS]).sum::<f64>();
    let best = (0..BINS).max_by(|&a, &b| smooth(a).total_cmp(&smooth(b)))?;
    let rough = (best as f64 + 0.5) / BINS as f64 * half_pi;
    // Length-weighted mean of the nearby angles (on the π/2 circle) refines the bin.
    let (mut s, mut c, mut near) = (0.0, 0.0, 0.0);
    for pc in pieces {
        let a = pc.line.angle();
        let off = wrap_quarter(a - rough);
        if off.abs() <= snap_deg.to_radians() {
            let l = pc.length();
            near += l;
            s += l * (4.0 * a).sin();
            c += l * (4.0 * a).cos();
        }
    }
    let theta = (s.atan2(c) / 4.0).rem_euclid(half_pi);
    (near >= 0.5 * total).then_some(theta)
}

/// An angle difference folded to [−π/4, π/4).
fn wrap_quarter(a: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    (a + q / 2.0).rem_euclid(q) - q / 2.0
}

/// Snap pieces within `snap_deg` of `theta` (mod π/2) onto that direction, through their
/// boundary's centroid.
pub fn snap(pieces: &mut [Piece], theta: f64, snap_deg: f64) {
    for pc in pieces {
        let off = wrap_quarter(pc.line.angle() - theta);
        if off.abs() <= snap_deg.to_radians() {
            let a = pc.line.d[1].atan2(pc.line.d[0]) - off;
            pc.line.d = [a.cos(), a.sin()];
        }
    }
}

/// Corners of a ring of fitted pieces: the intersections of consecutive lines, or, where two
/// lines are near-parallel, the shared boundary point projected onto both and averaged.
pub fn outline(pieces: &[Piece], p: &FitParams) -> Option<Outline> {
    let n = pieces.len();
    if n < 3 {
        return None;
    }
    // Free space is on the left of every line: its left normal is (−d.y, d.x).
    let lines: Vec<Line> = pieces
        .iter()
        .map(|pc| {
            let Line { c, d } = pc.line;
            Line {
                c: [c[0] + p.offset * d[1], c[1] - p.offset * d[0]],
                d,
            }
        })
        .collect();
    let mut verts = Vec::with_capacity(n);
    for k in 0..n {
        let shared = pieces[k].pts[0];
        verts.push(corner(&lines[(k + n - 1) % n], &lines[k], shared));
    }
    let classes = pieces.iter().map(|pc| pc.class).collect();
    let mut o = Outline { verts, classes };
    close_gaps(&mut o, p.gap);
    Some(o)
}

fn corner(a: &Line, b: &Line, shared: [f64; 2]) -> [f64; 2] {
    let cross = a.d[0] * b.d[1] - a.d[1] * b.d[0];
    if cross.abs() > 10f64.to_radians().sin() {
        let (dx, dy) = (b.c[0] - a.c[0], b.c[1] - a.c[1]);
        let t = (dx * b.d[1] - dy * b.d[0]) / cross;
        let x = [a.c[0] + t * a.d[0], a.c[1] + t * a.d[1]];
        if dist(x, shared) <= 6.0 {
            return x;
        }
    }
    let (pa, pb) = (a.project(shared), b.project(shared));
    [(pa[0] + pb[0]) / 2.0, (pa[1] + pb[1]) / 2.0]
}

/// Open stretches up to `gap` long between two walls are wall (a missed bit of a wall, not a
/// doorway: doorways are wider).
fn close_gaps(o: &mut Outline, gap: f64) {
    let n = o.classes.len();
    if n < 3 || o.classes.iter().all(|&c| c == BEYOND_OPEN) {
        return;
    }
    let len = |i: usize| dist(o.verts[i], o.verts[(i + 1) % n]);
    let Some(start) = (0..n).find(|&i| o.classes[i] == BEYOND_WALL) else {
        return;
    };
    let mut k = 1;
    while k < n {
        let i = (start + k) % n;
        if o.classes[i] != BEYOND_OPEN {
            k += 1;
            continue;
        }
        let mut m = 0;
        let mut total = 0.0;
        while k + m < n && o.classes[(start + k + m) % n] == BEYOND_OPEN {
            total += len((start + k + m) % n);
            m += 1;
        }
        let after = (start + k + m) % n;
        if total <= gap && o.classes[after] == BEYOND_WALL {
            for j in 0..m {
                o.classes[(start + k + j) % n] = BEYOND_WALL;
            }
        }
        k += m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staircase_fit_finds_its_mid_line() {
        // A 1-in-2 staircase: y rises one cell every two cells of x.
        let mut pts = vec![[0.0, 0.0]];
        for k in 0..20 {
            let x = 2.0 * k as f64;
            pts.push([x + 2.0, k as f64]);
            pts.push([x + 2.0, k as f64 + 1.0]);
        }
        let l = fit_line(&pts).unwrap();
        assert!((l.d[1] / l.d[0] - 0.5).abs() < 0.02, "{l:?}");
    }

    #[test]
    fn douglas_peucker_keeps_corners() {
        let pts = [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [10.0, 5.0]];
        assert_eq!(douglas_peucker(&pts, 0.5), vec![0, 2, 3]);
    }
}
