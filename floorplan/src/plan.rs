//! The pipeline: grid → free mask → rings → fitted outlines → walls, rooms and doors in metres.
use geo::{Area, Contains, Coord, LineString, Point, Polygon};
use ogm::{Cell, GridMeta, TrinaryGrid};

use crate::VectorError;
use crate::rooms::{self, RoomParams};
use crate::segments::{self, FitParams, Outline, Piece};
use crate::walls::{self, BEYOND_OPEN, BEYOND_WALL, Ring};

/// Vectoriser settings (metres, m² and degrees; converted to cells with the map's resolution).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VectorOptions {
    /// Free specks smaller than this are dropped.
    pub min_free_area_m2: f64,
    /// Enclosed non-free specks up to this size are filled (noise, not pillars).
    pub max_hole_area_m2: f64,
    /// Douglas–Peucker tolerance on the cell boundary, in cells.
    pub simplify_cells: f64,
    /// Snap wall directions within this many degrees of the dominant directions.
    pub snap_deg: f64,
    /// Merge consecutive or duplicate walls closer than this in direction.
    pub merge_deg: f64,
    /// Openings up to this long between two walls are closed.
    pub gap_close_m: f64,
    /// Smallest eroded area that counts as a room.
    pub room_min_area_m2: f64,
    /// Where the wall surface lies relative to the edge between a free and a non-free cell, in
    /// cells, positive into the non-free cell. 0 (default) suits maps sampled at cell centres;
    /// −0.5 suits HouseExpo's rasters, whose cells on the polygon's boundary are free
    /// ([`VectorOptions::houseexpo`]); +0.5 suits SLAM maps whose hit cells hold the surface.
    pub boundary_offset_cells: f64,
}

impl Default for VectorOptions {
    fn default() -> Self {
        VectorOptions {
            min_free_area_m2: 0.1,
            max_hole_area_m2: 0.05,
            simplify_cells: 0.75,
            snap_deg: 6.0,
            merge_deg: 4.0,
            gap_close_m: 0.3,
            room_min_area_m2: 0.5,
            boundary_offset_cells: 0.0,
        }
    }
}

impl VectorOptions {
    /// For maps drawn by HouseExpo's rule (the simulator's clean maps and what a generator
    /// trained on them draws): the boundary runs through the centres of the outermost free
    /// cells.
    pub fn houseexpo() -> Self {
        VectorOptions {
            boundary_offset_cells: -0.5,
            ..VectorOptions::default()
        }
    }

    fn validate(&self) -> Result<(), VectorError> {
        let checks: [(&'static str, f64, bool); 8] = [
            (
                "boundary_offset_cells",
                self.boundary_offset_cells,
                self.boundary_offset_cells.abs() <= 1.0,
            ),
            (
                "min_free_area_m2",
                self.min_free_area_m2,
                self.min_free_area_m2 >= 0.0,
            ),
            (
                "max_hole_area_m2",
                self.max_hole_area_m2,
                self.max_hole_area_m2 >= 0.0,
            ),
            (
                "simplify_cells",
                self.simplify_cells,
                self.simplify_cells > 0.0,
            ),
            (
                "snap_deg",
                self.snap_deg,
                (0.0..45.0).contains(&self.snap_deg),
            ),
            (
                "merge_deg",
                self.merge_deg,
                (0.0..45.0).contains(&self.merge_deg),
            ),
            ("gap_close_m", self.gap_close_m, self.gap_close_m >= 0.0),
            (
                "room_min_area_m2",
                self.room_min_area_m2,
                self.room_min_area_m2 > 0.0,
            ),
        ];
        for (key, v, ok) in checks {
            if !(v.is_finite() && ok) {
                return Err(VectorError::Option {
                    key,
                    msg: format!("{v} is out of range"),
                });
            }
        }
        Ok(())
    }
}

/// A wall face: a straight stretch of the free space's boundary with an occupied cell beyond.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    pub a: [f64; 2],
    pub b: [f64; 2],
}

impl Wall {
    pub fn length(&self) -> f64 {
        segments::dist(self.a, self.b)
    }
}

/// A room: its polygon (metres, outer ring counter-clockwise) and area.
#[derive(Clone, Debug, PartialEq)]
pub struct Room {
    pub id: u32,
    pub polygon: Polygon<f64>,
    pub area_m2: f64,
}

/// An opening between two rooms, spanned by a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Door {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub rooms: (u32, u32),
}

impl Door {
    pub fn width(&self) -> f64 {
        segments::dist(self.a, self.b)
    }
}

/// A vector floor plan in metres in the map frame.
#[derive(Clone, Debug, PartialEq)]
pub struct VectorPlan {
    /// The grid it came from (frame and extent).
    pub meta: GridMeta,
    /// Free space: outer rings counter-clockwise, holes clockwise.
    pub free: Vec<Polygon<f64>>,
    pub rooms: Vec<Room>,
    pub walls: Vec<Wall>,
    pub doors: Vec<Door>,
    /// Corners of the free space that touch a wall (not the map's edge).
    pub corners: Vec<[f64; 2]>,
}

impl VectorPlan {
    pub fn free_area_m2(&self) -> f64 {
        self.free.iter().map(|p| p.unsigned_area()).sum()
    }
}

/// Vectorise a trinary map. `what` names it in errors (e.g. its file).
pub fn vectorize(
    grid: &TrinaryGrid,
    what: &str,
    opts: &VectorOptions,
) -> Result<VectorPlan, VectorError> {
    opts.validate()?;
    let meta = *grid.meta();
    if meta.width == 0 || meta.height == 0 {
        return Err(VectorError::EmptyMap {
            what: what.into(),
            width: meta.width,
            height: meta.height,
        });
    }
    let res = meta.resolution;
    if !(res.is_finite() && res > 0.0) {
        return Err(VectorError::BadResolution {
            what: what.into(),
            resolution: res,
        });
    }
    let cells = |m2: f64| (m2 / (res * res)).round() as usize;
    let (w, h) = (meta.width, meta.height);
    let mask = walls::free_mask(
        grid,
        cells(opts.min_free_area_m2).max(1),
        cells(opts.max_hole_area_m2),
    );
    if mask.iter().all(|&m| m == 0) {
        let (unknown, _, occupied) = grid.counts();
        return Err(VectorError::NoFreeSpace {
            what: what.into(),
            unknown,
            occupied,
            min_area_m2: opts.min_free_area_m2,
        });
    }
    let data = grid.data();
    let rings = walls::trace(&mask, w, h, |c| match c {
        Some(i) if data[i] == Cell::Occupied => BEYOND_WALL,
        _ => BEYOND_OPEN,
    });
    let fit = FitParams {
        simplify: opts.simplify_cells,
        snap_deg: opts.snap_deg,
        merge_deg: opts.merge_deg,
        gap: opts.gap_close_m / res,
        offset: opts.boundary_offset_cells,
    };
    let outlines = fit_outlines(&rings, &fit);
    let to_m = |p: [f64; 2]| {
        let (x, y) = meta.origin.transform(p[0] * res, p[1] * res);
        [x, y]
    };
    let free = free_polygons(&rings, &outlines, &to_m);
    let walls = merge_duplicates(wall_faces(&outlines, &to_m), opts.merge_deg, res);
    let corners = wall_corners(&outlines, w, h, &to_m);
    let room_params = RoomParams {
        min_area_m2: opts.room_min_area_m2,
    };
    let (room_of, _) = rooms::segment(&mask, w, h, res, &room_params);
    let rooms = room_polygons(&room_of, w, h, opts.simplify_cells, &to_m);
    let doors = rooms::openings(&room_of, w, h)
        .into_iter()
        .map(|o| Door {
            a: to_m(o.a),
            b: to_m(o.b),
            rooms: o.rooms,
        })
        .collect();
    Ok(VectorPlan {
        meta,
        free,
        rooms,
        walls,
        doors,
        corners,
    })
}

/// Fit every ring, snap all pieces to the map's dominant direction when it is near-Manhattan,
/// then intersect consecutive lines. `None` where a ring degenerates (fewer than 3 pieces).
fn fit_outlines(rings: &[Ring], fit: &FitParams) -> Vec<Option<Outline>> {
    let mut pieces: Vec<Vec<Piece>> = rings.iter().map(|r| segments::fit_ring(r, fit)).collect();
    let all: Vec<Piece> = pieces.iter().flatten().cloned().collect();
    if let Some(theta) = segments::dominant_direction(&all, fit.snap_deg) {
        for p in &mut pieces {
            segments::snap(p, theta, fit.snap_deg);
        }
    }
    pieces.iter().map(|p| segments::outline(p, fit)).collect()
}

fn ring_m(verts: &[[f64; 2]], to_m: &impl Fn([f64; 2]) -> [f64; 2]) -> LineString<f64> {
    let mut cs: Vec<Coord<f64>> = verts
        .iter()
        .map(|&p| {
            let [x, y] = to_m(p);
            Coord { x, y }
        })
        .collect();
    if let Some(&first) = cs.first() {
        cs.push(first);
    }
    LineString::new(cs)
}

/// Outer rings with the holes they contain (decided on the exact lattice rings).
fn free_polygons(
    rings: &[Ring],
    outlines: &[Option<Outline>],
    to_m: &impl Fn([f64; 2]) -> [f64; 2],
) -> Vec<Polygon<f64>> {
    let lattice = |r: &Ring| {
        let mut cs: Vec<Coord<f64>> = r
            .verts
            .iter()
            .map(|v| Coord {
                x: v[0] as f64,
                y: v[1] as f64,
            })
            .collect();
        cs.push(cs[0]);
        Polygon::new(LineString::new(cs), vec![])
    };
    let outers: Vec<usize> = (0..rings.len())
        .filter(|&i| rings[i].signed_area() > 0.0 && outlines[i].is_some())
        .collect();
    let outer_lattice: Vec<Polygon<f64>> = outers.iter().map(|&i| lattice(&rings[i])).collect();
    let mut holes: Vec<Vec<LineString<f64>>> = vec![Vec::new(); outers.len()];
    for (i, r) in rings.iter().enumerate() {
        let Some(o) = &outlines[i] else { continue };
        if r.signed_area() >= 0.0 {
            continue;
        }
        // A point just left of the hole's first edge lies in the free space around it.
        let [x, y] = r.verts[0];
        let [nx, ny] = r.verts[1];
        let (dx, dy) = ((nx - x).signum() as f64, (ny - y).signum() as f64);
        let probe = Point::new(
            x as f64 + 0.5 * dx - 0.25 * dy,
            y as f64 + 0.5 * dy + 0.25 * dx,
        );
        let owner = (0..outers.len())
            .filter(|&k| outer_lattice[k].contains(&probe))
            .min_by(|&a, &b| {
                outer_lattice[a]
                    .unsigned_area()
                    .total_cmp(&outer_lattice[b].unsigned_area())
            });
        if let Some(k) = owner {
            holes[k].push(ring_m(&o.verts, to_m));
        }
    }
    outers
        .iter()
        .zip(holes)
        .filter_map(|(&i, hs)| {
            let o = outlines[i].as_ref()?;
            Some(Polygon::new(ring_m(&o.verts, to_m), hs))
        })
        .collect()
}

fn wall_faces(outlines: &[Option<Outline>], to_m: &impl Fn([f64; 2]) -> [f64; 2]) -> Vec<Wall> {
    let mut out = Vec::new();
    for o in outlines.iter().flatten() {
        let n = o.verts.len();
        for i in 0..n {
            if o.classes[i] == BEYOND_WALL {
                out.push(Wall {
                    a: to_m(o.verts[i]),
                    b: to_m(o.verts[(i + 1) % n]),
                });
            }
        }
    }
    out
}

/// Outline vertices next to a wall edge, away from the grid's edge (where the map, not the
/// building, ends).
fn wall_corners(
    outlines: &[Option<Outline>],
    w: usize,
    h: usize,
    to_m: &impl Fn([f64; 2]) -> [f64; 2],
) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let inside =
        |p: [f64; 2]| p[0] > 0.5 && p[1] > 0.5 && p[0] < w as f64 - 0.5 && p[1] < h as f64 - 0.5;
    for o in outlines.iter().flatten() {
        let n = o.verts.len();
        for i in 0..n {
            let touches = o.classes[i] == BEYOND_WALL || o.classes[(i + n - 1) % n] == BEYOND_WALL;
            if touches && inside(o.verts[i]) {
                out.push(to_m(o.verts[i]));
            }
        }
    }
    out
}

/// Drop a wall that lies along a longer one (within half a cell, directions within
/// `merge_deg`, mostly overlapping): one face found twice.
fn merge_duplicates(mut walls: Vec<Wall>, merge_deg: f64, res: f64) -> Vec<Wall> {
    walls.sort_by(|a, b| b.length().total_cmp(&a.length()));
    let mut kept: Vec<Wall> = Vec::with_capacity(walls.len());
    let cos_tol = merge_deg.to_radians().cos();
    'next: for wl in walls {
        let len = wl.length();
        if len <= 1e-9 {
            continue;
        }
        let d = [(wl.b[0] - wl.a[0]) / len, (wl.b[1] - wl.a[1]) / len];
        for k in &kept {
            let kl = k.length();
            let kd = [(k.b[0] - k.a[0]) / kl, (k.b[1] - k.a[1]) / kl];
            if (d[0] * kd[0] + d[1] * kd[1]).abs() < cos_tol {
                continue;
            }
            let line = segments::Line { c: k.a, d: kd };
            let near = line.distance(wl.a) <= 0.5 * res && line.distance(wl.b) <= 0.5 * res;
            let t = |p: [f64; 2]| (p[0] - k.a[0]) * kd[0] + (p[1] - k.a[1]) * kd[1];
            let (t0, t1) = (t(wl.a).min(t(wl.b)), t(wl.a).max(t(wl.b)));
            let overlap = (t1.min(kl) - t0.max(0.0)).max(0.0);
            if near && overlap >= 0.8 * len {
                continue 'next;
            }
        }
        kept.push(wl);
    }
    kept
}

/// Each room's region traced and simplified (Douglas–Peucker on the lattice ring).
fn room_polygons(
    room_of: &[u32],
    w: usize,
    h: usize,
    simplify: f64,
    to_m: &impl Fn([f64; 2]) -> [f64; 2],
) -> Vec<Room> {
    use geo::Simplify;
    let rings = walls::trace(room_of, w, h, |_| 0);
    let mut best: std::collections::BTreeMap<u32, (f64, Polygon<f64>)> = Default::default();
    for r in &rings {
        let a = r.signed_area();
        if a <= 0.0 {
            continue;
        }
        let verts: Vec<[f64; 2]> = r.verts.iter().map(|v| [v[0] as f64, v[1] as f64]).collect();
        let poly = Polygon::new(ring_m(&verts, to_m), vec![]);
        // Tolerance in metres: `simplify` cells at this map's scale.
        let scale = segments::dist(to_m([0.0, 0.0]), to_m([1.0, 0.0]));
        let poly = poly.simplify(simplify * scale);
        if best.get(&r.label).is_none_or(|(ba, _)| a > *ba) {
            best.insert(r.label, (a, poly));
        }
    }
    best.into_iter()
        .map(|(id, (_, polygon))| Room {
            id,
            area_m2: polygon.unsigned_area(),
            polygon,
        })
        .collect()
}
