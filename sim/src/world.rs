//! The simulated world of one plan: ground-truth raster, clean plan map, wall segments,
//! optional random furniture and clutter.

use houseexpo::Plan;
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::SimError;
use crate::clutter::{ClutterCounts, place_clutter};
use crate::config::{Engine, SimConfig};
use crate::pixel::round_half_even;
use crate::segments::{Segment, SegmentIndex};

mod build;
pub(crate) use build::add_obstacle;
pub use build::fill_polygon;
use build::{boundary_segments, check_size, make_circle, place_obstacles};

/// PseudoSLAM's obstacle border: 1 px from the JSON reader plus 10 px of padding, on the low
/// side of each axis; the high side gets 10 (the reader's canvas ends on the polygon's last
/// lattice row/column).
const PSEUDO_PAD_LOW: i64 = 11;
const PSEUDO_PAD_HIGH: i64 = 10;

#[derive(Clone, Debug)]
pub struct World {
    plan_id: String,
    engine: Engine,
    meta: GridMeta,
    /// Ground truth: true where the robot and the laser meet an obstacle (outside, walls, furniture).
    occupied: Vec<bool>,
    /// Cells inside the plan polygon (the clean map's free space; furniture not removed).
    plan_free: Vec<bool>,
    n_plan_free: usize,
    index: SegmentIndex,
    furniture: Vec<Vec<[f64; 2]>>,
    clutter: ClutterCounts,
    /// PseudoSLAM engine: the disc patch of `make_circle(r)` as (dx, dy) cell offsets.
    crash_patch: Vec<(i64, i64)>,
    radius_px: i64,
}

impl World {
    /// Build the world of `plan` at the config's resolution; furniture is drawn from `seed`.
    pub fn from_plan(plan: &Plan, cfg: &SimConfig, seed: u64) -> Result<World, SimError> {
        cfg.validate()?;
        let plan_err = |m: String| SimError::Plan {
            plan: plan.id.clone(),
            message: m,
        };
        if plan.verts.len() < 3 {
            return Err(plan_err(format!(
                "needs at least 3 vertices, has {}",
                plan.verts.len()
            )));
        }
        if plan
            .verts
            .iter()
            .any(|v| !(v[0].is_finite() && v[1].is_finite()))
        {
            return Err(plan_err("has a non-finite vertex coordinate".into()));
        }
        let res = cfg.resolution_m;
        let (meta, poly_cells, poly_world, lattice) = match cfg.engine {
            Engine::Exact => {
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for v in &plan.verts {
                    for k in 0..2 {
                        lo[k] = lo[k].min(v[k]);
                        hi[k] = hi[k].max(v[k]);
                    }
                }
                let w = ((hi[0] - lo[0] + 2.0 * cfg.margin_m) / res).ceil().max(1.0);
                let h = ((hi[1] - lo[1] + 2.0 * cfg.margin_m) / res).ceil().max(1.0);
                check_size(plan, cfg, w, h)?;
                let origin = Pose2::new(lo[0] - cfg.margin_m, lo[1] - cfg.margin_m, 0.0);
                let meta = GridMeta::new(w as usize, h as usize, res, origin);
                // Cell-centre coordinates: the centre of cell i sits at i.
                let cells: Vec<[f64; 2]> = plan
                    .verts
                    .iter()
                    .map(|v| [(v[0] - origin.x) / res - 0.5, (v[1] - origin.y) / res - 0.5])
                    .collect();
                (meta, cells, plan.verts.clone(), false)
            }
            Engine::Pseudoslam => {
                let m2p = cfg.meter2pixel();
                // Truncation toward zero after an f64 multiply, as NumPy's astype(int).
                let px: Vec<[i64; 2]> = plan
                    .verts
                    .iter()
                    .map(|v| [(v[0] * m2p) as i64, (v[1] * m2p) as i64])
                    .collect();
                let xmin = px.iter().map(|p| p[0]).min().unwrap_or(0);
                let xmax = px.iter().map(|p| p[0]).max().unwrap_or(0);
                let ymin = px.iter().map(|p| p[1]).min().unwrap_or(0);
                let ymax = px.iter().map(|p| p[1]).max().unwrap_or(0);
                let w = (xmax - xmin + 1 + PSEUDO_PAD_LOW + PSEUDO_PAD_HIGH) as f64;
                let h = (ymax - ymin + 1 + PSEUDO_PAD_LOW + PSEUDO_PAD_HIGH) as f64;
                check_size(plan, cfg, w, h)?;
                let origin = Pose2::new(
                    ((xmin - PSEUDO_PAD_LOW) as f64 - 0.5) / m2p,
                    ((ymin - PSEUDO_PAD_LOW) as f64 - 0.5) / m2p,
                    0.0,
                );
                let meta = GridMeta::new(w as usize, h as usize, 1.0 / m2p, origin);
                let cells: Vec<[f64; 2]> = px
                    .iter()
                    .map(|p| {
                        [
                            (p[0] - xmin + PSEUDO_PAD_LOW) as f64,
                            (p[1] - ymin + PSEUDO_PAD_LOW) as f64,
                        ]
                    })
                    .collect();
                let world: Vec<[f64; 2]> = px
                    .iter()
                    .map(|p| [p[0] as f64 / m2p, p[1] as f64 / m2p])
                    .collect();
                (meta, cells, world, true)
            }
        };
        let mut plan_free = vec![false; meta.len()];
        if lattice {
            // The original's OpenCV fill (Bresenham edge pixels included), from the houseexpo
            // rasterizer; its 11-cell border gives exactly PseudoSLAM's padded world.
            let opts = houseexpo::RasterOptions {
                resolution: res,
                border_cells: PSEUDO_PAD_LOW as usize,
                max_cells: cfg.max_cells as usize,
                fill: houseexpo::FillRule::OpenCv,
            };
            let g = houseexpo::rasterize(plan, &opts).map_err(|e| plan_err(e.to_string()))?;
            if g.width() != meta.width || g.height() != meta.height {
                return Err(plan_err(format!(
                    "rasterizer returned {}×{} cells, expected {}×{}",
                    g.width(),
                    g.height(),
                    meta.width,
                    meta.height
                )));
            }
            for (f, c) in plan_free.iter_mut().zip(g.data()) {
                *f = *c == Cell::Free;
            }
        } else {
            fill_polygon(
                &poly_cells,
                meta.width,
                meta.height,
                false,
                &mut plan_free,
                true,
            );
        }
        let n_plan_free = plan_free.iter().filter(|&&f| f).count();
        if n_plan_free == 0 {
            return Err(plan_err(format!("has no free cell at resolution {res} m")));
        }
        let mut segments: Vec<Segment> = (0..poly_world.len())
            .map(|i| Segment {
                a: poly_world[i],
                b: poly_world[(i + 1) % poly_world.len()],
                wall: true,
            })
            .filter(|s| s.length() > 0.0)
            .collect();
        let mut occupied: Vec<bool> = plan_free.iter().map(|f| !f).collect();
        let obstacles = place_obstacles(&meta, &plan_free, &mut occupied, &mut segments, cfg, seed);
        Ok(World::assemble(
            plan.id.clone(),
            cfg,
            meta,
            occupied,
            plan_free,
            segments,
            obstacles,
        ))
    }

    /// The world of a clean raster plan (a map_server image, e.g. a drawn floor plan) in its
    /// own frame: free cells are floor, occupied and unknown cells are obstacles. It is
    /// resampled to the config's resolution (a cell is an obstacle if any plan cell it overlaps
    /// is, so 1-pixel walls stay closed), its walls are the boundary edges between floor and
    /// obstacle cells, and furniture is drawn from `seed` as for a HouseExpo plan.
    pub fn from_raster(
        id: &str,
        plan: &TrinaryGrid,
        cfg: &SimConfig,
        seed: u64,
    ) -> Result<World, SimError> {
        cfg.validate()?;
        let pm = *plan.meta();
        let res = cfg.resolution_m;
        let (w, h) = (
            (pm.width as f64 * pm.resolution / res).ceil().max(1.0),
            (pm.height as f64 * pm.resolution / res).ceil().max(1.0),
        );
        if w * h > cfg.max_cells as f64 {
            return Err(SimError::TooLarge {
                plan: id.to_string(),
                width: w as u64,
                height: h as u64,
                resolution: res,
                cells: (w * h) as u64,
                max_cells: cfg.max_cells,
            });
        }
        let meta = GridMeta::new(w as usize, h as usize, res, pm.origin);
        let obstacle = |x0: f64, x1: f64, y0: f64, y1: f64| {
            let (a, b) = pm.world_to_grid(x0, y0);
            let (c, d) = pm.world_to_grid(x1, y1);
            let (ix0, ix1) = (
                a.floor() as i64,
                (c.ceil() as i64 - 1).max(a.floor() as i64),
            );
            let (iy0, iy1) = (
                b.floor() as i64,
                (d.ceil() as i64 - 1).max(b.floor() as i64),
            );
            (iy0..=iy1)
                .any(|iy| (ix0..=ix1).any(|ix| plan.get_i(ix, iy).is_none_or(|c| *c != Cell::Free)))
        };
        let mut plan_free = vec![false; meta.len()];
        for iy in 0..meta.height {
            for ix in 0..meta.width {
                let (x0, y0) = (
                    meta.origin.x + ix as f64 * res,
                    meta.origin.y + iy as f64 * res,
                );
                plan_free[iy * meta.width + ix] = !obstacle(x0, x0 + res, y0, y0 + res);
            }
        }
        if !plan_free.iter().any(|&f| f) {
            return Err(SimError::Plan {
                plan: id.to_string(),
                message: format!("has no free cell at resolution {res} m"),
            });
        }
        let mut occupied: Vec<bool> = plan_free.iter().map(|f| !f).collect();
        let mut segments = boundary_segments(&meta, &occupied);
        let obstacles = place_obstacles(&meta, &plan_free, &mut occupied, &mut segments, cfg, seed);
        Ok(World::assemble(
            id.to_string(),
            cfg,
            meta,
            occupied,
            plan_free,
            segments,
            obstacles,
        ))
    }

    fn assemble(
        plan_id: String,
        cfg: &SimConfig,
        meta: GridMeta,
        occupied: Vec<bool>,
        plan_free: Vec<bool>,
        segments: Vec<Segment>,
        (furniture, clutter): (Vec<Vec<[f64; 2]>>, ClutterCounts),
    ) -> World {
        let res = meta.resolution;
        let size = [meta.width as f64 * res, meta.height as f64 * res];
        let origin = [meta.origin.x, meta.origin.y];
        let bucket = (8.0 * res).max(0.25);
        let index = SegmentIndex::new(segments, origin, size, bucket);
        let radius_px = (cfg.robot.radius_m * cfg.meter2pixel()).round_ties_even() as i64;
        let crash_patch = if cfg.engine == Engine::Pseudoslam {
            make_circle(radius_px)
        } else {
            Vec::new()
        };
        let n_plan_free = plan_free.iter().filter(|&&f| f).count();
        World {
            plan_id,
            engine: cfg.engine,
            meta,
            occupied,
            plan_free,
            n_plan_free,
            index,
            furniture,
            clutter,
            crash_patch,
            radius_px,
        }
    }

    pub fn plan_id(&self) -> &str {
        &self.plan_id
    }
    pub fn engine(&self) -> Engine {
        self.engine
    }
    pub fn meta(&self) -> &GridMeta {
        &self.meta
    }
    pub fn segments(&self) -> &[Segment] {
        self.index.segments()
    }
    pub fn index(&self) -> &SegmentIndex {
        &self.index
    }
    pub fn furniture(&self) -> &[Vec<[f64; 2]>] {
        &self.furniture
    }
    /// The chairs, tables and shelves placed ([`crate::clutter`]); their legs and outlines are
    /// in [`Self::segments`] (not walls) and [`Self::occupied`].
    pub fn clutter(&self) -> ClutterCounts {
        self.clutter
    }
    /// Ground-truth obstacle flags, row-major, row 0 at the bottom.
    pub fn occupied(&self) -> &[bool] {
        &self.occupied
    }
    pub fn plan_free(&self) -> &[bool] {
        &self.plan_free
    }
    pub fn n_plan_free(&self) -> usize {
        self.n_plan_free
    }
    /// Cells free in the ground truth (plan free minus furniture).
    pub fn n_free(&self) -> usize {
        self.occupied.iter().filter(|&&o| !o).count()
    }

    pub fn is_occupied_cell(&self, ix: i64, iy: i64) -> bool {
        match self.meta.checked(ix, iy) {
            Some((x, y)) => self.occupied[self.meta.index(x, y)],
            None => true,
        }
    }

    /// The ground truth as a trinary map (free / occupied, nothing unknown).
    pub fn ground_truth(&self) -> TrinaryGrid {
        let data = self
            .occupied
            .iter()
            .map(|&o| if o { Cell::Occupied } else { Cell::Free })
            .collect();
        TrinaryGrid::from_vec(self.meta, data)
            .unwrap_or_else(|| TrinaryGrid::new(self.meta, Cell::Unknown))
    }

    /// The complete clean map of the plan: free inside the polygon, occupied on the cells just
    /// outside it (8-neighbours of free cells: the walls as a floor plan draws them), unknown
    /// beyond. Furniture is clutter, not plan, so it is not in it.
    pub fn clean_map(&self) -> TrinaryGrid {
        let (w, h) = (self.meta.width, self.meta.height);
        let mut out = vec![Cell::Unknown; w * h];
        for iy in 0..h {
            for ix in 0..w {
                let i = iy * w + ix;
                if self.plan_free[i] {
                    out[i] = Cell::Free;
                    continue;
                }
                let near_free = (-1i64..=1).any(|dy| {
                    (-1i64..=1).any(|dx| {
                        self.meta
                            .checked(ix as i64 + dx, iy as i64 + dy)
                            .is_some_and(|(x, y)| self.plan_free[y * w + x])
                    })
                });
                if near_free {
                    out[i] = Cell::Occupied;
                }
            }
        }
        TrinaryGrid::from_vec(self.meta, out)
            .unwrap_or_else(|| TrinaryGrid::new(self.meta, Cell::Unknown))
    }

    /// Does a robot of `radius` centred at `p` touch an obstacle or leave the world?
    pub fn collides(&self, p: [f64; 2], radius: f64) -> bool {
        match self.engine {
            Engine::Exact => {
                let (ix, iy) = self.meta.world_to_cell_unbounded(p[0], p[1]);
                if self.is_occupied_cell(ix, iy) {
                    return true;
                }
                self.index.min_distance(p, radius) < radius
            }
            Engine::Pseudoslam => {
                // PseudoSLAM `robotCrashed`: within the grid shrunk by r, then the disc patch
                // centred on the rounded pixel.
                let (gx, gy) = self.meta.world_to_grid(p[0], p[1]);
                let (col, row) = (gx - 0.5, gy - 0.5);
                let r = self.radius_px as f64;
                if !(row >= r
                    && row < self.meta.height as f64 - r
                    && col >= r
                    && col < self.meta.width as f64 - r)
                {
                    return true;
                }
                let (px, py) = (round_half_even(col) as i64, round_half_even(row) as i64);
                self.crash_patch
                    .iter()
                    .any(|&(dx, dy)| self.is_occupied_cell(px + dx, py + dy))
            }
        }
    }

    /// Is `p` inside the plan polygon's free space (ignoring furniture)?
    pub fn in_plan(&self, p: [f64; 2]) -> bool {
        self.meta
            .world_to_cell(p[0], p[1])
            .is_some_and(|(x, y)| self.plan_free[self.meta.index(x, y)])
    }

    /// `n` collision-free poses drawn from `seed` (benchmarks, scripted views).
    pub fn sample_free_poses(
        &self,
        n: usize,
        radius: f64,
        seed: u64,
    ) -> Result<Vec<Pose2>, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| self.sample_free_pose(&mut rng, radius, 0.0))
            .collect()
    }

    /// A collision-free pose with at least `clearance` to any obstacle, uniformly over free cells.
    pub fn sample_free_pose(
        &self,
        rng: &mut impl Rng,
        radius: f64,
        clearance: f64,
    ) -> Result<Pose2, SimError> {
        let need = radius.max(clearance);
        let tries = 100_000;
        let res = self.meta.resolution;
        for _ in 0..tries {
            let i = rng.random_range(0..self.meta.len());
            if self.occupied[i] {
                continue;
            }
            let (cx, cy) = self
                .meta
                .cell_center(i % self.meta.width, i / self.meta.width);
            let p = match self.engine {
                Engine::Exact => [
                    cx + rng.random_range(-0.5..0.5) * res,
                    cy + rng.random_range(-0.5..0.5) * res,
                ],
                Engine::Pseudoslam => [cx, cy],
            };
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            if !self.collides(p, radius)
                && (need <= radius || self.index.min_distance(p, need) >= need)
            {
                return Ok(Pose2::new(p[0], p[1], yaw));
            }
        }
        Err(SimError::NoFreeSpace {
            plan: self.plan_id.clone(),
            radius,
            clearance,
            tries,
        })
    }
}

#[cfg(test)]
mod tests;
