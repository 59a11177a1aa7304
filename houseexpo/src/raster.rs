//! Rasterizing a plan with the original HouseExpo lattice rule.
//!
//! HouseExpo (`pseudoslam/envs/simulator/jsonReader.py`, `pseudoslam/viz/vis_maps.py`) scales the
//! vertices by `meter2pixel`, **truncates toward zero**, shifts so the minimum lands on
//! `border` and fills the integer polygon with OpenCV. The filled pixels are exactly the lattice
//! points inside or on that integer polygon (Pick's theorem count `A + B/2 + 1`), which is what
//! this module computes: a scanline pass with the half-open crossing rule fills the interior and
//! every lattice point of every edge is marked free as well.
//!
//! Grid geometry (world = JSON coordinates, y up): with `m = 1/resolution`,
//! `X = trunc(x·m)`, `Y = trunc(y·m)`, `x_min = min X`, `y_min = min Y`, `b = border_cells`,
//! the grid has `width = X_max − X_min + 2b`, `height = Y_max − Y_min + 2b` (the original
//! canvas size), and cell `(ix, iy)` is the lattice point `(X_min − b + ix, Y_min − b + iy)`.
//! Its centre sits on that lattice point in metres, so
//! `origin = ((X_min − b − ½)/m, (Y_min − b − ½)/m)`. Row `iy` of the grid is row `iy` of the
//! HouseExpo PNG (which draws JSON y downwards); written top row first our image is its mirror.

use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};

use crate::{Plan, PlanError};

/// How to rasterize a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterOptions {
    /// Metres per cell (`1/meter2pixel`).
    pub resolution: f64,
    /// Occupied margin in cells around the plan's lattice extent (HouseExpo's `border_pad`):
    /// `b` cells on the left/bottom, `b − 1` beyond the last lattice point on the right/top.
    pub border_cells: usize,
    /// Refuse grids larger than this many cells (a guard against absurd inputs).
    pub max_cells: usize,
    /// Which cells on the polygon's edges count as free.
    pub fill: FillRule,
}

/// Which cells along the polygon's edges are free; the interior is the same for both.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FillRule {
    /// OpenCV `drawContours(..., thickness = -1)` as HouseExpo called it: interior lattice
    /// points plus every pixel of each edge's 8-connected Bresenham line (OpenCV's
    /// `LineIterator`, drawn left to right). Reproduces the original renders.
    #[default]
    OpenCv,
    /// Lattice points inside or exactly on the integer polygon (Pick's theorem count
    /// `A + B/2 + 1`); differs from `OpenCv` only by Bresenham pixels just outside slanted edges.
    Lattice,
}

impl Default for RasterOptions {
    /// 0.05 m/cell with the simulator's 1-cell border (`jsonReader.read_json`).
    fn default() -> Self {
        RasterOptions {
            resolution: 0.05,
            border_cells: 1,
            max_cells: 1 << 28,
            fill: FillRule::OpenCv,
        }
    }
}

impl RasterOptions {
    /// Exactly the published HouseExpo PNG renders: 100 px/m, 25 px border.
    pub fn houseexpo_png() -> Self {
        RasterOptions {
            resolution: 0.01,
            border_cells: 25,
            ..Default::default()
        }
    }

    /// `meter2pixel` for this resolution; snapped to an integer when within 1e-9 of one, so
    /// that 0.05 m gives exactly 20 like the original configs.
    pub fn pixels_per_metre(&self) -> f64 {
        let m = 1.0 / self.resolution;
        let r = m.round();
        if (m - r).abs() <= 1e-9 * m.abs() {
            r
        } else {
            m
        }
    }
}

/// Integer lattice polygon of a plan: `trunc(v · meter2pixel)` per vertex.
pub fn lattice_polygon(plan: &Plan, pixels_per_metre: f64) -> Vec<[i64; 2]> {
    plan.verts
        .iter()
        .map(|v| {
            [
                (v[0] * pixels_per_metre).trunc() as i64,
                (v[1] * pixels_per_metre).trunc() as i64,
            ]
        })
        .collect()
}

/// Rasterize a (validated) plan: free inside or on the truncated polygon, occupied elsewhere.
/// `file` names the plan in errors.
pub fn rasterize(plan: &Plan, opts: &RasterOptions) -> Result<TrinaryGrid, PlanError> {
    let file = plan.id.as_str();
    let raster_err = |msg: String| PlanError::Raster {
        file: file.to_string(),
        msg,
    };
    if !(opts.resolution.is_finite() && opts.resolution > 0.0) {
        return Err(raster_err(format!(
            "resolution {} m/cell; expected a positive number",
            opts.resolution
        )));
    }
    if plan.verts.len() < 3 || !plan.verts.iter().flatten().all(|c| c.is_finite()) {
        return Err(raster_err(
            "expected at least 3 finite vertices (validate the plan first)".into(),
        ));
    }
    let m = opts.pixels_per_metre();
    let lim = (i64::MAX / 8) as f64;
    if plan.verts.iter().flatten().any(|c| (c * m).abs() > lim) {
        return Err(raster_err(
            "coordinates too large for this resolution".into(),
        ));
    }
    let poly = lattice_polygon(plan, m);
    let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for q in &poly {
        for a in 0..2 {
            lo[a] = lo[a].min(q[a]);
            hi[a] = hi[a].max(q[a]);
        }
    }
    let b = opts.border_cells as i64;
    let w = hi[0] - lo[0] + 2 * b;
    let h = hi[1] - lo[1] + 2 * b;
    let cells = (w as u128) * (h as u128);
    if w <= 0 || h <= 0 || cells > opts.max_cells as u128 {
        return Err(raster_err(format!(
            "grid would be {w} × {h} cells; expected a positive size of at most {} cells",
            opts.max_cells
        )));
    }
    let (w, h) = (w as usize, h as usize);
    // Shift so that the grid's cell (0, 0) is lattice point (X_min − b, Y_min − b).
    let shifted: Vec<[i64; 2]> = poly
        .iter()
        .map(|q| [q[0] - lo[0] + b, q[1] - lo[1] + b])
        .collect();
    let res = 1.0 / m;
    let origin = Pose2::new(
        ((lo[0] - b) as f64 - 0.5) * res,
        ((lo[1] - b) as f64 - 0.5) * res,
        0.0,
    );
    let meta = GridMeta::new(w, h, res, origin);
    let mut data = vec![Cell::Occupied; w * h];
    fill_polygon(&shifted, w, h, opts.fill, &mut data);
    TrinaryGrid::from_vec(meta, data).ok_or_else(|| raster_err("internal size mismatch".into()))
}

/// One edge crossing of a scanline: exact position (for sorting) and the first/last lattice
/// column at or right of / at or left of it.
#[derive(Clone, Copy)]
struct Crossing {
    x: f64,
    ceil: i64,
    floor: i64,
}

fn div_floor(a: i64, b: i64) -> i64 {
    let q = a / b;
    if (a % b != 0) && ((a < 0) != (b < 0)) {
        q - 1
    } else {
        q
    }
}

/// Mark free the lattice points `(col, row)` of a `w × h` raster inside the integer polygon
/// `poly` (even–odd scanline rule, as OpenCV's fill) and its edges drawn by `rule`.
pub(crate) fn fill_polygon(
    poly: &[[i64; 2]],
    w: usize,
    h: usize,
    rule: FillRule,
    data: &mut [Cell],
) {
    let n = poly.len();
    let (wi, hi) = (w as i64, h as i64);
    // Crossings of row y by edge (a, b) under the half-open rule ymin ≤ y < ymax, gathered per
    // row in CSR form (count, prefix-sum, fill).
    let row_span = |a: [i64; 2], b: [i64; 2]| {
        let (y0, y1) = (a[1].min(b[1]), a[1].max(b[1]));
        (y0.max(0), y1.min(hi))
    };
    let mut start = vec![0usize; h + 1];
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if a[1] == b[1] {
            continue;
        }
        let (r0, r1) = row_span(a, b);
        for r in r0..r1 {
            start[r as usize + 1] += 1;
        }
    }
    for k in 1..=h {
        start[k] += start[k - 1];
    }
    let mut next = start.clone();
    let mut xs = vec![
        Crossing {
            x: 0.0,
            ceil: 0,
            floor: 0
        };
        start[h]
    ];
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if a[1] == b[1] {
            continue;
        }
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (r0, r1) = row_span(a, b);
        for r in r0..r1 {
            let num = (r - a[1]) * dx;
            let fl = a[0] + div_floor(num, dy);
            let exact = num % dy == 0;
            xs[next[r as usize]] = Crossing {
                x: a[0] as f64 + num as f64 / dy as f64,
                floor: fl,
                ceil: if exact { fl } else { fl + 1 },
            };
            next[r as usize] += 1;
        }
    }
    for r in 0..h {
        let row = &mut xs[start[r]..start[r + 1]];
        row.sort_unstable_by(|p, q| p.x.total_cmp(&q.x));
        let cells = &mut data[r * w..(r + 1) * w];
        for pair in row.chunks_exact(2) {
            let c0 = pair[0].ceil.max(0);
            let c1 = pair[1].floor.min(wi - 1);
            if c0 <= c1 {
                cells[c0 as usize..=c1 as usize].fill(Cell::Free);
            }
        }
    }
    let mut set = |x: i64, y: i64| {
        if (0..wi).contains(&x) && (0..hi).contains(&y) {
            data[y as usize * w + x as usize] = Cell::Free;
        }
    };
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        match rule {
            FillRule::Lattice => lattice_segment(a, b, &mut set),
            FillRule::OpenCv => bresenham8(a, b, &mut set),
        }
    }
}

/// Every lattice point exactly on segment `a`–`b`.
fn lattice_segment(a: [i64; 2], b: [i64; 2], set: &mut impl FnMut(i64, i64)) {
    {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let g = gcd(dx.unsigned_abs(), dy.unsigned_abs()) as i64;
        let (sx, sy) = if g == 0 { (0, 0) } else { (dx / g, dy / g) };
        for k in 0..=g {
            set(a[0] + k * sx, a[1] + k * sy);
        }
    }
}

/// OpenCV's 8-connected `LineIterator` with `leftToRight = true`: start at the left end, one
/// pixel per step of the major axis; the minor offset at step `k` is `d·k/D` rounded half
/// toward the start (`err = D − 2d`, minor step when `err < 0`), i.e. `ceil((2dk − D)/2D)`.
fn bresenham8(a: [i64; 2], b: [i64; 2], set: &mut impl FnMut(i64, i64)) {
    let (a, b) = if b[0] < a[0] { (b, a) } else { (a, b) };
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    let sy = if dy < 0 { -1 } else { 1 };
    let ady = dy.abs();
    // (major length D, minor length d, major step, minor step)
    let (big, small, major, minor) = if ady > dx {
        (ady, dx, [0, sy], [1, 0])
    } else {
        (dx, ady, [1, 0], [0, sy])
    };
    if big == 0 {
        set(a[0], a[1]);
        return;
    }
    for k in 0..=big {
        let m = -div_floor(-(2 * small * k - big), 2 * big); // ceil division
        set(
            a[0] + k * major[0] + m * minor[0],
            a[1] + k * major[1] + m * minor[1],
        );
    }
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// Number of lattice points inside or on a simple integer polygon, by Pick's theorem
/// (`A + B/2 + 1`): an independent check of [`rasterize`]'s free-cell count.
pub fn pick_count(poly: &[[i64; 2]]) -> i128 {
    let n = poly.len();
    let mut twice_area: i128 = 0;
    let mut boundary: i128 = 0;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        twice_area += a[0] as i128 * b[1] as i128 - b[0] as i128 * a[1] as i128;
        boundary += gcd((b[0] - a[0]).unsigned_abs(), (b[1] - a[1]).unsigned_abs()) as i128;
    }
    // A + B/2 + 1 = (2A + B + 2) / 2, exact for lattice polygons.
    (twice_area.abs() + boundary + 2) / 2
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(poly: &[[i64; 2]], w: usize, h: usize) -> Vec<Cell> {
        let mut d = vec![Cell::Occupied; w * h];
        fill_polygon(poly, w, h, FillRule::Lattice, &mut d);
        d
    }

    fn line(a: [i64; 2], b: [i64; 2]) -> Vec<(i64, i64)> {
        let mut v = Vec::new();
        bresenham8(a, b, &mut |x, y| v.push((x, y)));
        v
    }

    #[test]
    fn bresenham_follows_opencv_line_iterator() {
        // Hand-traced from OpenCV's LineIterator (err = dx − 2dy; minor step when err < 0).
        assert_eq!(
            line([0, 0], [4, 1]),
            vec![(0, 0), (1, 0), (2, 0), (3, 1), (4, 1)]
        );
        // Drawn from the left end, so reversing the edge gives the same pixels.
        assert_eq!(line([4, 1], [0, 0]), line([0, 0], [4, 1]));
        assert_eq!(line([0, 0], [1, 3]), vec![(0, 0), (0, 1), (1, 2), (1, 3)]);
        assert_eq!(line([0, 3], [2, 0]), vec![(0, 3), (1, 2), (1, 1), (2, 0)]);
        assert_eq!(line([2, 2], [2, 2]), vec![(2, 2)]);
        assert_eq!(line([0, 0], [3, 3]).len(), 4);
    }

    #[test]
    fn opencv_rule_adds_only_pixels_next_to_slanted_edges() {
        let tri = [[0, 0], [7, 0], [0, 3]];
        let mut lat = vec![Cell::Occupied; 64];
        let mut cv = vec![Cell::Occupied; 64];
        fill_polygon(&tri, 8, 8, FillRule::Lattice, &mut lat);
        fill_polygon(&tri, 8, 8, FillRule::OpenCv, &mut cv);
        let extra: Vec<usize> = (0..64).filter(|&i| cv[i] != lat[i]).collect();
        assert!(
            lat.iter()
                .zip(&cv)
                .all(|(l, c)| *l != Cell::Free || *c == Cell::Free)
        );
        // The hypotenuse from (0,3) to (7,0): Bresenham rounds x·3/7 to the nearest row.
        assert!(!extra.is_empty());
        for i in extra {
            let (x, y) = ((i % 8) as f64, (i / 8) as f64);
            let dist = (3.0 * x + 7.0 * y - 21.0) / (58f64).sqrt();
            assert!(dist > 0.0 && dist < 0.5, "({x}, {y}) at {dist}");
        }
    }

    fn free(d: &[Cell]) -> usize {
        d.iter().filter(|c| **c == Cell::Free).count()
    }

    #[test]
    fn square_fills_its_lattice_points_inclusive() {
        let d = run(&[[1, 1], [1, 4], [4, 4], [4, 1]], 6, 6);
        assert_eq!(free(&d), 16);
        assert_eq!(d[6 + 1], Cell::Free);
        assert_eq!(d[4 * 6 + 4], Cell::Free);
        assert_eq!(d[0], Cell::Occupied);
        assert_eq!(d[5 * 6 + 5], Cell::Occupied);
    }

    #[test]
    fn triangle_matches_pick_and_hand_count() {
        // Right triangle (0,0),(4,0),(0,4): points with x,y ≥ 0, x + y ≤ 4 → 15.
        let tri = [[0, 0], [4, 0], [0, 4]];
        assert_eq!(pick_count(&tri), 15);
        let d = run(&tri, 5, 5);
        assert_eq!(free(&d), 15);
        assert_eq!(d[4], Cell::Free); // (4, 0)
        assert_eq!(d[5 + 4], Cell::Occupied); // (4, 1)
    }

    #[test]
    fn slanted_concave_polygon_matches_pick() {
        let poly = [[0, 0], [3, 7], [6, 5], [11, 9], [13, 0], [7, 4]];
        let d = run(&poly, 14, 10);
        // 51 by an independent brute-force point-in-polygon count.
        assert_eq!(free(&d), 51);
        assert_eq!(pick_count(&poly), 51);
    }

    #[test]
    fn one_cell_gap_between_walls_stays_occupied() {
        // U shape: two 2-wide arms with one lattice column (x = 3) between x = 2 and x = 4.
        let u = [
            [0, 0],
            [0, 5],
            [2, 5],
            [2, 1],
            [4, 1],
            [4, 5],
            [6, 5],
            [6, 0],
        ];
        let d = run(&u, 7, 6);
        assert_eq!(d[3 * 7 + 3], Cell::Occupied);
        assert_eq!(d[7 + 3], Cell::Free); // on the bottom of the notch
        assert_eq!(free(&d) as i128, pick_count(&u));
    }

    #[test]
    fn pixels_per_metre_snaps_to_integers() {
        let o = |r| RasterOptions {
            resolution: r,
            ..Default::default()
        };
        assert_eq!(o(0.05).pixels_per_metre(), 20.0);
        assert_eq!(o(0.01).pixels_per_metre(), 100.0);
        assert!((o(0.03).pixels_per_metre() - 33.333333333333336).abs() < 1e-9);
    }
}
