//! Building a world: obstacles placed, boundaries traced into segments, polygons filled.
use super::*;

/// The walls of a cell raster: every edge between an obstacle cell and a free one, as
/// segments merged along rows and columns (a straight wall is one segment per side).
pub(super) fn boundary_segments(meta: &GridMeta, obstacle: &[bool]) -> Vec<Segment> {
    let (w, h, r) = (meta.width as i64, meta.height as i64, meta.resolution);
    let (ox, oy) = (meta.origin.x, meta.origin.y);
    let obs = |x: i64, y: i64| x < 0 || y < 0 || x >= w || y >= h || obstacle[(y * w + x) as usize];
    let mut out = Vec::new();
    // Horizontal edges lie on the lines y = k between rows k−1 and k, vertical ones on x = k.
    let at = |horizontal: bool, k: i64, i: i64| {
        if horizontal {
            [ox + i as f64 * r, oy + k as f64 * r]
        } else {
            [ox + k as f64 * r, oy + i as f64 * r]
        }
    };
    for (horizontal, lines, len) in [(true, h, w), (false, w, h)] {
        for k in 0..=lines {
            // The side the obstacle is on, where cells `i` on either side of line `k` differ.
            let side = |i: i64| -> Option<bool> {
                if i >= len {
                    return None;
                }
                let (a, b) = if horizontal {
                    (obs(i, k - 1), obs(i, k))
                } else {
                    (obs(k - 1, i), obs(k, i))
                };
                (a != b).then_some(a)
            };
            // A run continues while the side stays the same.
            let mut run: Option<(i64, bool)> = None;
            for i in 0..=len {
                let s = side(i);
                if let Some((i0, s0)) = run
                    && s != Some(s0)
                {
                    out.push(Segment {
                        a: at(horizontal, k, i0),
                        b: at(horizontal, k, i),
                        wall: true,
                    });
                    run = None;
                }
                if run.is_none()
                    && let Some(s) = s
                {
                    run = Some((i, s));
                }
            }
        }
    }
    out
}

/// Furniture, then clutter: what a world holds besides its walls.
pub(super) fn place_obstacles(
    meta: &GridMeta,
    plan_free: &[bool],
    occupied: &mut [bool],
    segments: &mut Vec<Segment>,
    cfg: &SimConfig,
    seed: u64,
) -> (Vec<Vec<[f64; 2]>>, ClutterCounts) {
    let furniture = place_furniture(meta, plan_free, occupied, segments, cfg, seed);
    let clutter = place_clutter(
        meta,
        plan_free,
        occupied,
        segments,
        &cfg.furniture.clutter,
        seed,
    );
    (furniture, clutter)
}

/// Random furniture (`cfg.furniture`) inside the plan's free space, clear of the walls and of
/// each other: filled into `occupied`, its outlines added to `segments` (not walls).
pub(super) fn place_furniture(
    meta: &GridMeta,
    plan_free: &[bool],
    occupied: &mut [bool],
    segments: &mut Vec<Segment>,
    cfg: &SimConfig,
    seed: u64,
) -> Vec<Vec<[f64; 2]>> {
    let res = meta.resolution;
    let size = [meta.width as f64 * res, meta.height as f64 * res];
    let origin = [meta.origin.x, meta.origin.y];
    let bucket = (8.0 * res).max(0.25);
    let mut furniture = Vec::new();
    if cfg.furniture.count > 0 {
        let walls = SegmentIndex::new(segments.clone(), origin, size, bucket);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_f00d);
        let mut placed: Vec<([f64; 2], f64)> = Vec::new();
        let f = &cfg.furniture;
        for _ in 0..f.count {
            for _try in 0..200 {
                let a = rng.random_range(f.min_size_m..=f.max_size_m) * 0.5;
                let b = rng.random_range(f.min_size_m..=f.max_size_m) * 0.5;
                let round = rng.random_bool(1.0 / 3.0);
                let theta = rng.random_range(0.0..std::f64::consts::TAU);
                let c = [
                    origin[0] + rng.random_range(0.0..size[0]),
                    origin[1] + rng.random_range(0.0..size[1]),
                ];
                let reach = if round { a } else { a.hypot(b) };
                let Some((ix, iy)) = meta.world_to_cell(c[0], c[1]) else {
                    continue;
                };
                if !plan_free[meta.index(ix, iy)]
                    || walls.min_distance(c, reach + f.clearance_m) < reach + f.clearance_m
                {
                    continue;
                }
                if placed
                    .iter()
                    .any(|(p, r)| (p[0] - c[0]).hypot(p[1] - c[1]) < r + reach + f.clearance_m)
                {
                    continue;
                }
                let poly: Vec<[f64; 2]> = if round {
                    (0..16)
                        .map(|k| {
                            let t = k as f64 * std::f64::consts::TAU / 16.0;
                            [c[0] + a * t.cos(), c[1] + a * t.sin()]
                        })
                        .collect()
                } else {
                    let (s, co) = theta.sin_cos();
                    [[-a, -b], [a, -b], [a, b], [-a, b]]
                        .iter()
                        .map(|p| [c[0] + co * p[0] - s * p[1], c[1] + s * p[0] + co * p[1]])
                        .collect()
                };
                placed.push((c, reach));
                furniture.push(poly);
                break;
            }
        }
        for poly in &furniture {
            add_obstacle(meta, poly, occupied, segments);
        }
    }
    furniture
}

/// Add a closed polygon (world metres) as an obstacle: its cells into `occupied` (those whose
/// centre is inside), its outline to `segments` (not walls). Returns the polygon in cell-centre
/// coordinates, for callers that mark it elsewhere too.
pub(crate) fn add_obstacle(
    meta: &GridMeta,
    poly: &[[f64; 2]],
    occupied: &mut [bool],
    segments: &mut Vec<Segment>,
) -> Vec<[f64; 2]> {
    let res = meta.resolution;
    let cells: Vec<[f64; 2]> = poly
        .iter()
        .map(|v| {
            [
                (v[0] - meta.origin.x) / res - 0.5,
                (v[1] - meta.origin.y) / res - 0.5,
            ]
        })
        .collect();
    fill_polygon(&cells, meta.width, meta.height, false, occupied, true);
    for i in 0..poly.len() {
        segments.push(Segment {
            a: poly[i],
            b: poly[(i + 1) % poly.len()],
            wall: false,
        });
    }
    cells
}

pub(super) fn check_size(plan: &Plan, cfg: &SimConfig, w: f64, h: f64) -> Result<(), SimError> {
    let cells = w * h;
    if !cells.is_finite() || cells > cfg.max_cells as f64 {
        return Err(SimError::TooLarge {
            plan: plan.id.clone(),
            width: w as u64,
            height: h as u64,
            resolution: cfg.resolution_m,
            cells: cells as u64,
            max_cells: cfg.max_cells,
        });
    }
    Ok(())
}

/// Fill a polygon given in cell-centre coordinates (centre of cell i at i): cells whose centre is
/// inside get `value`. With `lattice`, vertices are integers and centres on the boundary count
/// as inside (OpenCV's filled `drawContours`, Pick's "inside or on").
pub fn fill_polygon(
    poly: &[[f64; 2]],
    width: usize,
    height: usize,
    lattice: bool,
    out: &mut [bool],
    value: bool,
) {
    let n = poly.len();
    if n < 3 {
        return;
    }
    let (ymin, ymax) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[1]), b.max(p[1]))
        });
    let row0 = ymin.ceil().max(0.0) as usize;
    let row1 = (ymax.floor()).min(height as f64 - 1.0);
    if row1 < 0.0 {
        return;
    }
    let mut xs: Vec<f64> = Vec::new();
    for j in row0..=(row1 as usize) {
        let y = j as f64;
        xs.clear();
        for i in 0..n {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            if (p[1] <= y && y < q[1]) || (q[1] <= y && y < p[1]) {
                xs.push(p[0] + (y - p[1]) * (q[0] - p[0]) / (q[1] - p[1]));
            }
        }
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            let a = pair[0].ceil().max(0.0);
            let b = pair[1].floor().min(width as f64 - 1.0);
            if b < a {
                continue;
            }
            for i in a as usize..=b as usize {
                out[j * width + i] = value;
            }
        }
    }
    if lattice {
        for i in 0..n {
            let (p, q) = (poly[i], poly[(i + 1) % n]);
            let (dx, dy) = ((q[0] - p[0]) as i64, (q[1] - p[1]) as i64);
            let g = gcd(dx.unsigned_abs(), dy.unsigned_abs()).max(1) as i64;
            for k in 0..=g {
                let x = p[0] as i64 + dx / g * k;
                let y = p[1] as i64 + dy / g * k;
                if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                    out[y as usize * width + x as usize] = value;
                }
            }
        }
    }
}

pub(super) fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// PseudoSLAM `util.make_circle(r)`: cells hit by 361 angles × 30 radii, rounded.
pub(super) fn make_circle(r: i64) -> Vec<(i64, i64)> {
    let mut cells = Vec::new();
    for a in 0..361 {
        let ang = a as f64 * std::f64::consts::PI / 180.0;
        for k in 0..30 {
            let rho = if r == 0 {
                0.0
            } else {
                r as f64 * k as f64 / 29.0
            };
            let y = round_half_even(r as f64 + ang.sin() * rho) as i64 - r;
            let x = round_half_even(r as f64 + ang.cos() * rho) as i64 - r;
            // PseudoSLAM uses (row, col) = (y, x) image offsets; our rows are the same index.
            cells.push((x, y));
        }
    }
    cells.sort_unstable();
    cells.dedup();
    cells
}
