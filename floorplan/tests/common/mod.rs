//! Hand-made rasters of known polygons: a cell is free when its centre lies inside the
//! polygon, occupied when it is not but touches a free cell (8-neighbours; the wall a floor
//! plan draws), unknown beyond, as the simulator's clean maps are.
#![allow(dead_code)]
use geo::{Contains, Coord, LineString, Point, Polygon};
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};

pub const RES: f64 = 0.05;

pub fn polygon(outer: &[[f64; 2]], holes: &[Vec<[f64; 2]>]) -> Polygon<f64> {
    let ring = |pts: &[[f64; 2]]| {
        let mut cs: Vec<Coord<f64>> = pts.iter().map(|p| Coord { x: p[0], y: p[1] }).collect();
        cs.push(cs[0]);
        LineString::new(cs)
    };
    Polygon::new(ring(outer), holes.iter().map(|h| ring(h)).collect())
}

/// Raster of `poly` on a `w × h` grid at [`RES`] whose lower-left corner is `origin`.
pub fn raster(poly: &Polygon<f64>, w: usize, h: usize, origin: Pose2) -> TrinaryGrid {
    let meta = GridMeta::new(w, h, RES, origin);
    let mut free = vec![false; w * h];
    for iy in 0..h {
        for ix in 0..w {
            let (x, y) = meta.cell_center(ix, iy);
            free[iy * w + ix] = poly.contains(&Point::new(x, y));
        }
    }
    let mut data = vec![Cell::Unknown; w * h];
    for iy in 0..h as i64 {
        for ix in 0..w as i64 {
            let i = (iy as usize) * w + ix as usize;
            if free[i] {
                data[i] = Cell::Free;
                continue;
            }
            let near = (-1..=1).any(|dy| {
                (-1..=1).any(|dx| {
                    meta.checked(ix + dx, iy + dy)
                        .is_some_and(|(x, y)| free[y * w + x])
                })
            });
            if near {
                data[i] = Cell::Occupied;
            }
        }
    }
    TrinaryGrid::from_vec(meta, data).unwrap()
}

/// Rotate points by `angle` about `c`.
pub fn rotated(pts: &[[f64; 2]], angle: f64, c: [f64; 2]) -> Vec<[f64; 2]> {
    let (s, co) = angle.sin_cos();
    pts.iter()
        .map(|p| {
            let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
            [c[0] + co * dx - s * dy, c[1] + s * dx + co * dy]
        })
        .collect()
}

/// Two 4 × 4 m rooms side by side, split by a 0.1 m wall with a 0.8 m doorway (y 1.5–2.3).
pub fn room_with_door() -> Vec<[f64; 2]> {
    vec![
        [0.0, 0.0],
        [3.95, 0.0],
        [3.95, 1.5],
        [4.05, 1.5],
        [4.05, 0.0],
        [8.0, 0.0],
        [8.0, 4.0],
        [4.05, 4.0],
        [4.05, 2.3],
        [3.95, 2.3],
        [3.95, 4.0],
        [0.0, 4.0],
    ]
}

/// Offset so that no plan vertex lies on a cell edge.
pub fn origin() -> Pose2 {
    Pose2::new(-0.513, -0.531, 0.0)
}
