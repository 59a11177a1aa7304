//! Registration of a clean floor plan onto a map of the same building by a similarity transform
//! (scale, rotation, translation, and optionally a mirror: drawn plans are often flipped).
//!
//! Both maps are reduced to their walls (occupied cells). The cost of a transform is the mean
//! truncated distance of the plan's walls to the map's nearest wall plus that of the map's walls
//! (inside the plan's footprint) to the plan's, read from distance fields. The search runs
//! coarse to fine on wall pyramids: an exhaustive grid over mirror, scale, rotation and
//! translation at the coarsest level, then a pattern search of the best candidates down to the
//! full resolution. The result's `fit` (wall F1 within 2 cells) says whether the plan fits at
//! all, and [`align`] refuses a plan that does not.
use serde::{Deserialize, Serialize};

use crate::metrics::distance_transform_sq;
use crate::{Cell, Grid, GridMeta, TrinaryGrid};

/// `map = scale · R(rotation) · M · plan + (tx, ty)` in cell coordinates (x right, y up, cell
/// centres at integers), where `M` negates x when `mirror` is set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Similarity {
    pub scale: f64,
    /// Radians, counter-clockwise.
    pub rotation: f64,
    pub mirror: bool,
    pub tx: f64,
    pub ty: f64,
}

impl Similarity {
    /// The same map as a 2×3 matrix (what hot loops apply).
    fn affine(&self) -> Affine {
        let (s, c) = self.rotation.sin_cos();
        let m = if self.mirror { -1.0 } else { 1.0 };
        let k = self.scale;
        Affine {
            m: [m * k * c, -k * s, m * k * s, k * c],
            t: (self.tx, self.ty),
        }
    }

    pub fn apply(&self, p: (f64, f64)) -> (f64, f64) {
        self.affine().apply(p)
    }

    pub fn apply_inverse(&self, p: (f64, f64)) -> (f64, f64) {
        self.affine().inverse().apply(p)
    }
}

/// `p ↦ M p + t`.
#[derive(Clone, Copy, Debug)]
struct Affine {
    m: [f64; 4],
    t: (f64, f64),
}

impl Affine {
    fn apply(&self, (x, y): (f64, f64)) -> (f64, f64) {
        (
            self.m[0] * x + self.m[1] * y + self.t.0,
            self.m[2] * x + self.m[3] * y + self.t.1,
        )
    }

    fn inverse(&self) -> Affine {
        let [a, b, c, d] = self.m;
        let det = a * d - b * c;
        let m = [d / det, -b / det, -c / det, a / det];
        Affine {
            m,
            t: (
                -(m[0] * self.t.0 + m[1] * self.t.1),
                -(m[2] * self.t.0 + m[3] * self.t.1),
            ),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignOptions {
    /// Plan scales tried, relative to the estimate from the known areas: `[1/k, k]`.
    pub scale_span: f64,
    /// Also try the mirrored plan.
    pub allow_mirror: bool,
    /// Refuse when the wall F1 within 2 cells of the registered plan is below this...
    pub min_fit: f64,
    /// ...or when its walls lie farther than this from the map's on average (cells). The
    /// default passes ipa's hand-drawn Intel plan on the real Intel map (4.46) and refuses
    /// the real maps of one building with the other's plan (5.05) and the crafted unrelated
    /// plans of the tests (4.85): a thin margin, see docs/evaluation.md.
    pub max_residual_cells: f64,
}

impl Default for AlignOptions {
    fn default() -> Self {
        AlignOptions {
            scale_span: 2.0,
            allow_mirror: true,
            min_fit: 0.2,
            max_residual_cells: 4.75,
        }
    }
}

/// A registered plan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    pub map_from_plan: Similarity,
    /// Mean distance (cells) of the registered plan's walls to the map's, each truncated at
    /// [`RESIDUAL_CAP`].
    pub residual_cells: f64,
    /// Wall F1 within 2 cells of the registered plan against the map (map walls inside the
    /// plan's footprint).
    pub fit: f64,
}

/// Truncation of the reported residual, in cells.
pub const RESIDUAL_CAP: f64 = 10.0;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AlignError {
    #[error("the {0} has no occupied cells (walls) to register")]
    NoWalls(&'static str),
    #[error("the {0} has no known cells")]
    NoKnown(&'static str),
    #[error(
        "no similarity transform fits the plan to the map: the best one (scale {scale:.3}, \
         rotation {rotation_deg:.1}°, mirror {mirror}) leaves the plan's walls {residual:.2} \
         cells from the map's on average (at most {max_residual:.2} accepted) and matches \
         {fit:.2} of the walls within 2 cells (F1; at least {min_fit:.2} needed); are they the \
         same building?"
    )]
    NoFit {
        fit: f64,
        min_fit: f64,
        residual: f64,
        max_residual: f64,
        scale: f64,
        rotation_deg: f64,
        mirror: bool,
    },
}

/// Register `plan` onto `map`.
pub fn align(
    map: &TrinaryGrid,
    plan: &TrinaryGrid,
    opts: &AlignOptions,
) -> Result<Alignment, AlignError> {
    let map_walls = walls(map);
    let plan_walls = walls(plan);
    if map_walls.is_empty() {
        return Err(AlignError::NoWalls("map"));
    }
    if plan_walls.is_empty() {
        return Err(AlignError::NoWalls("plan"));
    }
    let (map_area, map_c) = known_area(map).ok_or(AlignError::NoKnown("map"))?;
    let (plan_area, plan_c) = known_area(plan).ok_or(AlignError::NoKnown("plan"))?;
    let scale0 = (map_area / plan_area).sqrt();

    let levels = pyramid_levels(map);
    let map_pyr: Vec<Level> = (0..=levels).map(|l| Level::new(map, l)).collect();
    // Plan blocks about as large as the map's at each level, in metres of the map.
    let plan_pyr: Vec<Level> = (0..=levels)
        .map(|l| {
            let lp = (l as f64 - scale0.log2()).round().clamp(0.0, 10.0) as usize;
            Level::new(plan, lp)
        })
        .collect();

    let problem = |l: usize| Problem {
        map: &map_pyr[l],
        plan: &plan_pyr[l],
        plan_c,
    };
    let seeds = coarse_candidates(&problem(levels), scale0, map_c, opts);
    let mut best: Option<(f64, Similarity)> = None;
    for seed in seeds {
        let mut pose = seed;
        for l in (0..=levels).rev() {
            pose = refine(&problem(l), pose, f64::from(1u32 << l));
        }
        let t = pose.similarity(plan_c);
        let c = problem(0).cost(&t);
        if best.is_none_or(|(b, _)| c < b) {
            best = Some((c, t));
        }
    }
    let Some((_, t)) = best else {
        return Err(AlignError::NoWalls("plan"));
    };
    let (residual_cells, fit) = fit_of(map, plan, &t);
    if fit < opts.min_fit || residual_cells > opts.max_residual_cells {
        return Err(AlignError::NoFit {
            fit,
            min_fit: opts.min_fit,
            residual: residual_cells,
            max_residual: opts.max_residual_cells,
            scale: t.scale,
            rotation_deg: t.rotation.to_degrees(),
            mirror: t.mirror,
        });
    }
    Ok(Alignment {
        map_from_plan: t,
        residual_cells,
        fit,
    })
}

/// Draw a grid on `map_meta`'s cells through `t` (map cells from grid cells): each map cell takes
/// the grid cell it falls on (nearest), unknown outside. [`warp_plan`] adds the plan's walls.
pub fn warp_cells(plan: &TrinaryGrid, map_meta: &GridMeta, t: &Similarity) -> TrinaryGrid {
    let mut out = Grid::new(*map_meta, Cell::Unknown);
    let (w, h) = (map_meta.width, map_meta.height);
    let inv = t.affine().inverse();
    for y in 0..h {
        for x in 0..w {
            let (px, py) = inv.apply((x as f64, y as f64));
            let c = plan
                .get_i(px.round() as i64, py.round() as i64)
                .copied()
                .unwrap_or(Cell::Unknown);
            out.data_mut()[y * w + x] = c;
        }
    }
    out
}

/// The plan drawn on the map's grid: each map cell takes the class of the plan cell it falls
/// in (Unknown outside the plan), and every plan wall cell marks the map cell it lands in, so
/// walls survive a plan drawn at a finer scale.
pub fn warp_plan(plan: &TrinaryGrid, map_meta: &GridMeta, t: &Similarity) -> TrinaryGrid {
    let mut out = warp_cells(plan, map_meta, t);
    let (w, h) = (map_meta.width, map_meta.height);
    for (x, y) in walls(plan) {
        let (mx, my) = t.apply((x, y));
        let (ix, iy) = (mx.round() as i64, my.round() as i64);
        if ix >= 0 && iy >= 0 && (ix as usize) < w && (iy as usize) < h {
            out.data_mut()[iy as usize * w + ix as usize] = Cell::Occupied;
        }
    }
    out
}

/// Residual and wall F1 within 2 cells of the plan registered by `t` against the map.
fn fit_of(map: &TrinaryGrid, plan: &TrinaryGrid, t: &Similarity) -> (f64, f64) {
    let warped = warp_plan(plan, map.meta(), t);
    let occ = |g: &TrinaryGrid| g.map(|&c| c == Cell::Occupied);
    let to_map = distance_transform_sq(&occ(map));
    let to_plan = distance_transform_sq(&occ(&warped));
    let footprint = distance_transform_sq(&warped.map(|&c| c != Cell::Unknown));
    let (mut n_plan, mut near_plan, mut sum) = (0u64, 0u64, 0.0);
    let (mut n_map, mut near_map) = (0u64, 0u64);
    for (i, c) in warped.data().iter().enumerate() {
        if *c == Cell::Occupied {
            n_plan += 1;
            near_plan += u64::from(to_map[i] <= 4.0 + 1e-9);
            sum += to_map[i].sqrt().min(RESIDUAL_CAP);
        }
    }
    for (i, c) in map.data().iter().enumerate() {
        if *c == Cell::Occupied && footprint[i] <= 4.0 + 1e-9 {
            n_map += 1;
            near_map += u64::from(to_plan[i] <= 4.0 + 1e-9);
        }
    }
    let p = near_plan as f64 / n_plan.max(1) as f64;
    let r = near_map as f64 / n_map.max(1) as f64;
    let f1 = if p + r > 0.0 {
        2.0 * p * r / (p + r)
    } else {
        0.0
    };
    (sum / n_plan.max(1) as f64, f1)
}

/// Occupied cell centres.
fn walls(g: &TrinaryGrid) -> Vec<(f64, f64)> {
    g.iter_cells()
        .filter(|(_, c)| **c == Cell::Occupied)
        .map(|((x, y), _)| (x as f64, y as f64))
        .collect()
}

/// Known cells' count and centroid.
fn known_area(g: &TrinaryGrid) -> Option<(f64, (f64, f64))> {
    let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for ((x, y), c) in g.iter_cells() {
        if *c != Cell::Unknown {
            n += 1.0;
            sx += x as f64;
            sy += y as f64;
        }
    }
    (n > 0.0).then(|| (n, (sx / n, sy / n)))
}

/// Levels so that the coarsest map is at most ~64 cells across.
fn pyramid_levels(map: &TrinaryGrid) -> usize {
    let mut side = map.width().max(map.height());
    let mut l = 0;
    while side > 64 && l < 8 {
        side = side.div_ceil(2);
        l += 1;
    }
    l
}

/// One pyramid level of a map: its walls at `2^l`-cell blocks, their distance field (in level
/// cells), wall sample points (full-resolution cell coordinates) and the known-cell mask.
struct Level {
    factor: f64,
    width: usize,
    height: usize,
    /// Distance to the nearest wall, in full-resolution cells, truncated at `cap`.
    dist: Vec<f32>,
    known: Vec<bool>,
    /// Wall block centres in full-resolution cell coordinates.
    points: Vec<(f64, f64)>,
    cap: f64,
}

/// Wall samples per level (an even subsample keeps the cost of a transform bounded).
const MAX_POINTS: usize = 1500;

impl Level {
    fn new(g: &TrinaryGrid, l: usize) -> Level {
        let f = 1usize << l;
        let (w, h) = (g.width().div_ceil(f), g.height().div_ceil(f));
        let mut walls = vec![0usize; w * h];
        let mut known = vec![false; w * h];
        for ((x, y), c) in g.iter_cells() {
            let i = (y / f) * w + x / f;
            walls[i] += usize::from(*c == Cell::Occupied);
            known[i] |= *c != Cell::Unknown;
        }
        // A block is a wall when a line could cross it (half its side in occupied cells, for
        // broken walls): specks of clutter then vanish at coarse levels instead of filling them.
        let min_cells = (f / 2).max(1);
        let occ: Vec<bool> = walls.iter().map(|&n| n >= min_cells).collect();
        let meta = GridMeta::new(w, h, 1.0, crate::Pose2::default());
        // The footprint reaches two blocks past the known cells: walls drawn on the border
        // of a plan's known area must count as inside it.
        let near = distance_transform_sq(
            &Grid::from_vec(meta, known.clone()).unwrap_or_else(|| Grid::new(meta, false)),
        );
        let known: Vec<bool> = near.iter().map(|&d| d <= 4.0).collect();
        let sites = Grid::from_vec(meta, occ.clone()).unwrap_or_else(|| Grid::new(meta, false));
        let cap = 3.0 * f as f64;
        let dist = distance_transform_sq(&sites)
            .into_iter()
            .map(|d| (d.sqrt() * f as f64).min(cap) as f32)
            .collect();
        let centre = (f as f64 - 1.0) / 2.0;
        let mut points: Vec<(f64, f64)> = (0..w * h)
            .filter(|&i| occ[i])
            .map(|i| (((i % w) * f) as f64 + centre, ((i / w) * f) as f64 + centre))
            .collect();
        let stride = points.len().div_ceil(MAX_POINTS);
        if stride > 1 {
            points = points.into_iter().step_by(stride).collect();
        }
        Level {
            factor: f as f64,
            width: w,
            height: h,
            dist,
            known,
            points,
            cap,
        }
    }

    /// Bilinear distance (full-resolution cells) at a full-resolution position; `cap` outside.
    fn distance(&self, (x, y): (f64, f64)) -> f64 {
        let centre = (self.factor - 1.0) / 2.0;
        let (gx, gy) = ((x - centre) / self.factor, (y - centre) / self.factor);
        let (x0, y0) = (gx.floor(), gy.floor());
        if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= self.width as f64 || y0 + 1.0 >= self.height as f64 {
            return self.cap;
        }
        let (ix, iy) = (x0 as usize, y0 as usize);
        let (fx, fy) = (gx - x0, gy - y0);
        let d = |x: usize, y: usize| f64::from(self.dist[y * self.width + x]);
        let top = d(ix, iy) * (1.0 - fx) + d(ix + 1, iy) * fx;
        let bottom = d(ix, iy + 1) * (1.0 - fx) + d(ix + 1, iy + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    fn is_known(&self, (x, y): (f64, f64)) -> bool {
        let (ix, iy) = ((x / self.factor).floor(), (y / self.factor).floor());
        ix >= 0.0
            && iy >= 0.0
            && (ix as usize) < self.width
            && (iy as usize) < self.height
            && self.known[iy as usize * self.width + ix as usize]
    }
}

struct Problem<'a> {
    map: &'a Level,
    plan: &'a Level,
    /// The plan's known-area centroid (plan cells): the pivot of scale and rotation.
    plan_c: (f64, f64),
}

impl Problem<'_> {
    /// Both directions: plan walls to map walls, and map walls inside the plan's footprint to
    /// plan walls (in map cells), each normalised by its cap.
    fn cost(&self, t: &Similarity) -> f64 {
        self.cost_of(t, &self.plan.points, &self.map.points)
    }

    /// [`Self::cost`] over the given plan and map wall samples.
    fn cost_of(&self, t: &Similarity, plan_pts: &[(f64, f64)], map_pts: &[(f64, f64)]) -> f64 {
        let a = t.affine();
        let there: f64 = plan_pts
            .iter()
            .map(|&p| self.map.distance(a.apply(p)))
            .sum();
        let there = there / (plan_pts.len().max(1) as f64 * self.map.cap);
        let (mut sum, mut n) = (0.0, 0usize);
        let inv = a.inverse();
        for &q in map_pts {
            let p = inv.apply(q);
            if self.plan.is_known(p) {
                sum += (self.plan.distance(p) * t.scale).min(self.map.cap);
                n += 1;
            }
        }
        // A footprint that covers few map walls is no match: count the uncovered as misses.
        let covered = n as f64 / map_pts.len().max(1) as f64;
        let back = if n == 0 {
            1.0
        } else {
            sum / (n as f64 * self.map.cap)
        };
        // Uncovered map walls cost as much as unmatched ones, so shrinking never pays.
        there + back * covered + (1.0 - covered)
    }
}

/// A transform as the search moves it: scale and rotation about the plan's centroid, which
/// lands at `(cx, cy)` on the map, so each parameter moves the plan independently.
#[derive(Clone, Copy, Debug)]
struct Pose {
    mirror: bool,
    scale: f64,
    rotation: f64,
    cx: f64,
    cy: f64,
}

impl Pose {
    fn similarity(&self, plan_c: (f64, f64)) -> Similarity {
        let linear = Similarity {
            scale: self.scale,
            rotation: self.rotation,
            mirror: self.mirror,
            tx: 0.0,
            ty: 0.0,
        };
        let c = linear.apply(plan_c);
        Similarity {
            tx: self.cx - c.0,
            ty: self.cy - c.1,
            ..linear
        }
    }
}

/// Coarse plan samples per transform in the exhaustive search.
const COARSE_POINTS: usize = 200;

/// The best few poses of an exhaustive coarse grid: mirror, 9 scales a quarter-octave apart,
/// 4° rotations, and translations two blocks apart over a third of the map either way.
fn coarse_candidates(
    p: &Problem,
    scale0: f64,
    map_c: (f64, f64),
    opts: &AlignOptions,
) -> Vec<Pose> {
    let mirrors: &[bool] = if opts.allow_mirror {
        &[false, true]
    } else {
        &[false]
    };
    let span = opts.scale_span.max(1.0);
    let n_scales = (span.log2() * 4.0).ceil() as i32;
    let f = p.map.factor;
    let reach = (p.map.width.max(p.map.height) as f64 / 6.0).ceil() as i32;
    let sparse = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        let stride = pts.len().div_ceil(COARSE_POINTS).max(1);
        pts.iter().copied().step_by(stride).collect()
    };
    let (plan_pts, map_pts) = (sparse(&p.plan.points), sparse(&p.map.points));
    let mut scored: Vec<(f64, Pose)> = Vec::new();
    for &mirror in mirrors {
        for k in -n_scales..=n_scales {
            let scale = scale0 * 2f64.powf(f64::from(k) / 4.0);
            for r in 0..90 {
                let rotation = f64::from(r) * 4f64.to_radians();
                let mut best = (f64::INFINITY, None);
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        let pose = Pose {
                            mirror,
                            scale,
                            rotation,
                            cx: map_c.0 + f64::from(2 * dx) * f,
                            cy: map_c.1 + f64::from(2 * dy) * f,
                        };
                        let cost = p.cost_of(&pose.similarity(p.plan_c), &plan_pts, &map_pts);
                        if cost < best.0 {
                            best = (cost, Some(pose));
                        }
                    }
                }
                if let (c, Some(pose)) = best {
                    scored.push((c, pose));
                }
            }
        }
    }
    // Rank by the two-sided cost, keep a few.
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    scored.truncate(40);
    let mut two: Vec<(f64, Pose)> = scored
        .into_iter()
        .map(|(_, pose)| (p.cost(&pose.similarity(p.plan_c)), pose))
        .collect();
    two.sort_by(|a, b| a.0.total_cmp(&b.0));
    two.into_iter().take(6).map(|(_, pose)| pose).collect()
}

/// Pattern search over the centroid's position, rotation and log-scale at one level; `cell`
/// is the level's block size in full-resolution cells.
fn refine(p: &Problem, mut pose: Pose, cell: f64) -> Pose {
    let mut cost = p.cost(&pose.similarity(p.plan_c));
    // A rotation step that moves the plan's far walls by about one block.
    let radius = (p.map.width.max(p.map.height) as f64 * p.map.factor / 2.0).max(1.0);
    let mut steps = [cell, cell, cell / radius, 0.5 * cell / radius];
    let min = [0.05, 0.05, 0.05 / radius, 0.02 / radius];
    while steps.iter().zip(&min).any(|(s, m)| s > m) {
        let mut improved = false;
        for k in 0..4 {
            if steps[k] <= min[k] {
                continue;
            }
            for sign in [1.0, -1.0] {
                let mut c = pose;
                match k {
                    0 => c.cx += sign * steps[0],
                    1 => c.cy += sign * steps[1],
                    2 => c.rotation += sign * steps[2],
                    _ => c.scale *= (sign * steps[3]).exp(),
                }
                let cc = p.cost(&c.similarity(p.plan_c));
                if cc < cost {
                    (pose, cost, improved) = (c, cc, true);
                    break;
                }
            }
        }
        if !improved {
            for s in &mut steps {
                *s *= 0.5;
            }
        }
    }
    pose
}
