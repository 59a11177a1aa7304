//! Real-map clutter (`furniture.clutter`): what a 2-D laser at 20–30 cm sees of an office.
//! Chairs and tables are clusters of leg dots (the seat and top are above the beam), shelves
//! stand against the walls. Rectangular blobs (`furniture.count`) alone teach a cleaner nothing
//! about the speckle that real maps have inside rooms.

use ogm::GridMeta;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::segments::{Segment, SegmentIndex};
use crate::world::{add_obstacle, fill_polygon};

/// How much clutter of each kind a world gets (numbers per world, placed where they fit).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClutterConfig {
    /// Four-legged chairs, 0.38–0.48 m square.
    #[serde(default)]
    pub chairs: usize,
    /// Four-legged tables, 0.7–1.4 × 0.6–0.9 m.
    #[serde(default)]
    pub tables: usize,
    /// Shelves and cabinets, 0.25–0.45 m deep and 0.6–2 m long, against a wall.
    #[serde(default)]
    pub shelves: usize,
}

impl ClutterConfig {
    pub fn is_off(&self) -> bool {
        self.chairs == 0 && self.tables == 0 && self.shelves == 0
    }
}

/// What was placed (fewer than asked where the plan has no room); recorded per sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClutterCounts {
    pub chairs: usize,
    pub tables: usize,
    pub shelves: usize,
}

impl ClutterCounts {
    pub fn is_empty(&self) -> bool {
        *self == ClutterCounts::default()
    }
}

const CHAIR_LEG_M: f64 = 0.02;
const TABLE_LEG_M: f64 = 0.03;
const TRIES: usize = 200;

/// Places clutter: obstacles go into the world's `occupied` cells and ray segments; `taken`
/// marks every cell a piece (with its footprint) or a wall or furniture holds, so pieces never
/// overlap.
struct Placer<'a> {
    meta: &'a GridMeta,
    occupied: &'a mut [bool],
    segments: &'a mut Vec<Segment>,
    taken: Vec<bool>,
    walls: SegmentIndex,
}

impl Placer<'_> {
    /// The cells of the disc of `radius` at `p` (None for any outside the grid).
    fn disc_cells(&self, p: [f64; 2], radius: f64) -> Option<Vec<usize>> {
        let r = (radius / self.meta.resolution).ceil() as i64;
        let (cx, cy) = self.meta.world_to_cell_unbounded(p[0], p[1]);
        let mut out = Vec::new();
        for y in cy - r..=cy + r {
            for x in cx - r..=cx + r {
                if x < 0 || y < 0 || x as usize >= self.meta.width || y as usize >= self.meta.height
                {
                    return None;
                }
                out.push(self.meta.index(x as usize, y as usize));
            }
        }
        Some(out)
    }

    /// Is the disc of `radius` at `p` free of walls, furniture and earlier pieces?
    fn clear(&self, p: [f64; 2], radius: f64) -> bool {
        self.disc_cells(p, radius)
            .is_some_and(|cells| cells.iter().all(|&i| !self.taken[i]))
    }

    fn claim(&mut self, p: [f64; 2], radius: f64) {
        for i in self.disc_cells(p, radius).unwrap_or_default() {
            self.taken[i] = true;
        }
    }

    /// Add a closed polygon (world metres) as an obstacle, and mark it taken.
    fn add(&mut self, poly: &[[f64; 2]]) {
        let cells = add_obstacle(self.meta, poly, self.occupied, self.segments);
        let (w, h) = (self.meta.width, self.meta.height);
        fill_polygon(&cells, w, h, false, &mut self.taken, true);
    }

    /// Legs at the corners of a `w` × `h` rectangle centred at `c`, turned by `theta`, if the
    /// footprint and a 0.1 m gap around it are clear.
    fn legs(&mut self, c: [f64; 2], [w, h]: [f64; 2], theta: f64, leg: f64) -> bool {
        let reach = 0.5 * w.hypot(h) + leg;
        if !self.clear(c, reach + 0.1) || self.walls.min_distance(c, reach + 0.1) < reach + 0.1 {
            return false;
        }
        for p in rectangle(c, [w, h], theta) {
            self.add(&disc(p, leg));
        }
        self.claim(c, reach);
        true
    }

    /// A shelf of `len` × `depth` against wall `wall` at fraction `u` of its length, on the
    /// wall's free side, if it fits.
    fn shelf(&mut self, wall: &Segment, u: f64, [len, depth]: [f64; 2]) -> bool {
        let (dx, dy) = (wall.b[0] - wall.a[0], wall.b[1] - wall.a[1]);
        let l = dx.hypot(dy);
        if l < len + 0.2 {
            return false;
        }
        let (tx, ty) = (dx / l, dy / l);
        let along = 0.1 + u * (l - len - 0.2) + 0.5 * len;
        let theta = ty.atan2(tx);
        for side in [1.0, -1.0] {
            // 2 cm off the wall, so its face and the wall stay two lines to the laser.
            let off = side * (0.02 + 0.5 * depth);
            let c = [
                wall.a[0] + tx * along - ty * off,
                wall.a[1] + ty * along + tx * off,
            ];
            let corners = rectangle(c, [len, depth], theta);
            if edge_points(&corners, self.meta.resolution).all(|p| self.clear(p, 0.0))
                && self.walls.min_distance(c, 0.5 * depth) >= 0.5 * depth
            {
                self.add(&corners);
                return true;
            }
        }
        false
    }
}

/// Corners of a `w` × `h` rectangle centred at `c`, turned by `theta`, counter-clockwise.
fn rectangle(c: [f64; 2], [w, h]: [f64; 2], theta: f64) -> [[f64; 2]; 4] {
    let (s, co) = theta.sin_cos();
    [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]].map(|[u, v]| {
        let (x, y) = (u * w, v * h);
        [c[0] + co * x - s * y, c[1] + s * x + co * y]
    })
}

/// Points every `step` along the two long edges of a rectangle (corners in [`rectangle`]
/// order) and its centre line.
fn edge_points(c: &[[f64; 2]; 4], step: f64) -> impl Iterator<Item = [f64; 2]> + '_ {
    let n = ((c[0][0] - c[1][0]).hypot(c[0][1] - c[1][1]) / step)
        .ceil()
        .max(1.0) as usize;
    (0..=n).flat_map(move |k| {
        let t = k as f64 / n as f64;
        let lerp = |a: [f64; 2], b: [f64; 2]| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        let (near, far) = (lerp(c[0], c[1]), lerp(c[3], c[2]));
        [near, far, lerp(near, far)]
    })
}

/// An octagon of radius `r` at `c` (a leg).
fn disc(c: [f64; 2], r: f64) -> Vec<[f64; 2]> {
    (0..8)
        .map(|k| {
            let t = k as f64 * std::f64::consts::FRAC_PI_4;
            [c[0] + r * t.cos(), c[1] + r * t.sin()]
        })
        .collect()
}

/// Place `cfg`'s clutter in a world whose walls are `segments` (furniture already in
/// `occupied` and `segments`); seeded by `seed`, independent of the furniture's draws.
pub(crate) fn place_clutter(
    meta: &GridMeta,
    plan_free: &[bool],
    occupied: &mut [bool],
    segments: &mut Vec<Segment>,
    cfg: &ClutterConfig,
    seed: u64,
) -> ClutterCounts {
    let mut counts = ClutterCounts::default();
    if cfg.is_off() {
        return counts;
    }
    let res = meta.resolution;
    let size = [meta.width as f64 * res, meta.height as f64 * res];
    let origin = [meta.origin.x, meta.origin.y];
    let walls_only: Vec<Segment> = segments.iter().copied().filter(|s| s.wall).collect();
    let long_walls: Vec<Segment> = walls_only
        .iter()
        .copied()
        .filter(|s| s.length() >= 0.8)
        .collect();
    let taken = plan_free
        .iter()
        .zip(occupied.iter())
        .map(|(&f, &o)| !f || o)
        .collect();
    let walls = SegmentIndex::new(segments.clone(), origin, size, (8.0 * res).max(0.25));
    let mut p = Placer {
        meta,
        occupied,
        segments,
        taken,
        walls,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x00c1_7e2a);
    let point = |rng: &mut ChaCha8Rng| {
        [
            origin[0] + rng.random_range(0.0..size[0]),
            origin[1] + rng.random_range(0.0..size[1]),
        ]
    };
    for _ in 0..cfg.shelves {
        if long_walls.is_empty() {
            break;
        }
        counts.shelves += (0..TRIES).any(|_| {
            let wall = long_walls[rng.random_range(0..long_walls.len())];
            let dims = [rng.random_range(0.6..=2.0), rng.random_range(0.25..=0.45)];
            p.shelf(&wall, rng.random_range(0.0..=1.0), dims)
        }) as usize;
    }
    for _ in 0..cfg.tables {
        counts.tables += (0..TRIES).any(|_| {
            let c = point(&mut rng);
            let dims = [rng.random_range(0.7..=1.4), rng.random_range(0.6..=0.9)];
            p.legs(
                c,
                dims,
                rng.random_range(0.0..std::f64::consts::PI),
                TABLE_LEG_M,
            )
        }) as usize;
    }
    for _ in 0..cfg.chairs {
        counts.chairs += (0..TRIES).any(|_| {
            let c = point(&mut rng);
            let s = rng.random_range(0.38..=0.48);
            p.legs(
                c,
                [s, s],
                rng.random_range(0.0..std::f64::consts::FRAC_PI_2),
                CHAIR_LEG_M,
            )
        }) as usize;
    }
    counts
}
