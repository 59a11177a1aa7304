//! Pair augmentation as in GAN-SLAM: a random rotation by any angle and a random square crop,
//! drawn once and applied identically to an erroneous map and its clean partner, then a resize
//! to the training size. Pure trinary grid operations:
//!
//! * rotation: nearest neighbour about the grid centre, onto a canvas that holds the whole
//!   rotated grid; cells from outside the source are Unknown;
//! * crop: a square of side `crop · max(w, h)` of the rotated canvas at a random position
//!   (parts outside the canvas are Unknown, so a crop of 1 is the whole map padded to a square);
//! * resize: nearest neighbour when enlarging; when shrinking, each output cell covers a box
//!   of source cells and is Occupied if any of them is (thin walls survive), else the majority
//!   of Free vs Unknown (ties → Free).
//!
//! With `native` the crop is a `size × size` window at the map's own resolution instead (no
//! resize): tiles for a fully convolutional generator that is later run tiled (`clean --tiled`)
//! at the resolution it was trained at, so walls keep their width in cells.
use ogm::{Cell, Grid, GridMeta, Pose2, ProbGrid, TrinaryGrid};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::AgentError;

/// Augmentation settings (config key `augment`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentParams {
    /// Draw a uniform rotation in [0, 2π); false keeps the map's own orientation.
    pub rotate: bool,
    /// Crop side as a fraction of the rotated map's longer side, drawn uniformly in
    /// [crop_min, crop_max]; both 1 disables cropping.
    pub crop_min: f64,
    pub crop_max: f64,
    /// Output images are `size × size` cells.
    pub size: usize,
    /// Crop a `size × size` window at native resolution (no resize); `crop_min`/`crop_max`
    /// are then unused.
    pub native: bool,
}

impl Default for AugmentParams {
    fn default() -> Self {
        AugmentParams {
            rotate: true,
            crop_min: 0.6,
            crop_max: 1.0,
            size: 256,
            native: false,
        }
    }
}

impl AugmentParams {
    pub fn validate(&self) -> Result<(), AgentError> {
        let bad = |key: &str, msg: String| {
            Err(AgentError::Config {
                key: key.into(),
                msg,
            })
        };
        if !(self.crop_min > 0.0 && self.crop_min <= self.crop_max && self.crop_max <= 1.5) {
            return bad(
                "augment.crop_min/crop_max",
                format!(
                    "expected 0 < crop_min ≤ crop_max ≤ 1.5, got {} and {}",
                    self.crop_min, self.crop_max
                ),
            );
        }
        if !(8..=4096).contains(&self.size) {
            return bad(
                "augment.size",
                format!("expected 8..=4096 cells, got {}", self.size),
            );
        }
        Ok(())
    }
}

/// One drawn augmentation, recorded in the manifest so a sample can be reproduced.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AugmentDraw {
    /// Rotation, radians (counter-clockwise).
    pub angle: f64,
    /// Crop side as a fraction of the rotated canvas's longer side.
    pub crop: f64,
    /// Crop position in [0, 1]² over the range of valid offsets.
    pub u: f64,
    pub v: f64,
}

impl AugmentDraw {
    pub const IDENTITY: AugmentDraw = AugmentDraw {
        angle: 0.0,
        crop: 1.0,
        u: 0.5,
        v: 0.5,
    };

    pub fn sample(params: &AugmentParams, rng: &mut impl Rng) -> AugmentDraw {
        let angle = if params.rotate {
            rng.random_range(0.0..std::f64::consts::TAU)
        } else {
            0.0
        };
        let crop = if params.crop_max > params.crop_min {
            rng.random_range(params.crop_min..=params.crop_max)
        } else {
            params.crop_min
        };
        AugmentDraw {
            angle,
            crop,
            u: rng.random_range(0.0..=1.0),
            v: rng.random_range(0.0..=1.0),
        }
    }
}

/// Rotate by `angle` about the grid centre (nearest neighbour), onto a canvas large enough for
/// the whole rotated grid. The canvas's origin keeps world coordinates meaningful.
pub fn rotate(src: &TrinaryGrid, angle: f64) -> TrinaryGrid {
    rotate_with(src, angle, Cell::Unknown)
}

/// [`rotate`] of any cell type; cells from outside the source take `fill`.
pub fn rotate_with<T: Copy>(src: &Grid<T>, angle: f64, fill: T) -> Grid<T> {
    let (w, h) = (src.width() as f64, src.height() as f64);
    let (s, c) = angle.sin_cos();
    let nw = (w * c.abs() + h * s.abs() - 1e-9).ceil().max(1.0) as usize;
    let nh = (w * s.abs() + h * c.abs() - 1e-9).ceil().max(1.0) as usize;
    let (cx, cy) = (0.5 * w, 0.5 * h);
    let (ncx, ncy) = (0.5 * nw as f64, 0.5 * nh as f64);
    let mut data = Vec::with_capacity(nw * nh);
    for oy in 0..nh {
        for ox in 0..nw {
            // Inverse rotation of the output cell centre into source cell coordinates.
            let (dx, dy) = (ox as f64 + 0.5 - ncx, oy as f64 + 0.5 - ncy);
            let (sx, sy) = (c * dx + s * dy + cx, -s * dx + c * dy + cy);
            let cell = if sx >= 0.0 && sy >= 0.0 && sx < w && sy < h {
                src.data()[sy as usize * src.width() + sx as usize]
            } else {
                fill
            };
            data.push(cell);
        }
    }
    // world_from_canvas: the canvas is the source frame rotated by `angle` about its centre.
    let m = src.meta();
    let res = m.resolution;
    let centre_world = m.origin.transform(cx * res, cy * res);
    let yaw = m.origin.yaw - angle;
    let (ys, yc) = yaw.sin_cos();
    let (ox, oy) = (-ncx * res, -ncy * res);
    let origin = Pose2::new(
        centre_world.0 + yc * ox - ys * oy,
        centre_world.1 + ys * ox + yc * oy,
        yaw,
    );
    let meta = GridMeta::new(
        nw,
        nh,
        res,
        ogm::Pose2 {
            yaw: ogm::wrap_angle(yaw),
            ..origin
        },
    );
    Grid::from_vec(meta, data).unwrap_or_else(|| Grid::new(meta, fill))
}

/// The source cell (along one axis) an output cell `o` of `size` samples when a window of
/// `side <= size` cells is enlarged (nearest neighbour).
fn nearest(o: usize, side: usize, size: usize) -> i64 {
    ((o as f64 + 0.5) * side as f64 / size as f64) as i64
}

/// The source cells `lo..hi` (along one axis) an output cell `o` covers when a window of
/// `side > size` cells is shrunk to `size`.
fn source_box(o: usize, side: usize, size: usize) -> (usize, usize) {
    let lo = o * side / size;
    (lo, ((o + 1) * side / size).max(lo + 1))
}

/// Square window of side `side` whose lower-left cell is `(x0, y0)` (may lie partly outside;
/// those cells are Unknown), resized to `size × size`.
pub fn crop_resize(src: &TrinaryGrid, x0: i64, y0: i64, side: usize, size: usize) -> TrinaryGrid {
    let side = side.max(1);
    let mut out = Vec::with_capacity(size * size);
    let at = |x: i64, y: i64| src.get_i(x, y).copied().unwrap_or(Cell::Unknown);
    for oy in 0..size {
        for ox in 0..size {
            let cell = if side <= size {
                at(x0 + nearest(ox, side, size), y0 + nearest(oy, side, size))
            } else {
                let (bx0, bx1) = source_box(ox, side, size);
                let (by0, by1) = source_box(oy, side, size);
                let (mut free, mut unknown, mut occ) = (0usize, 0usize, false);
                'box_: for by in by0..by1 {
                    for bx in bx0..bx1 {
                        match at(x0 + bx as i64, y0 + by as i64) {
                            Cell::Occupied => {
                                occ = true;
                                break 'box_;
                            }
                            Cell::Free => free += 1,
                            Cell::Unknown => unknown += 1,
                        }
                    }
                }
                if occ {
                    Cell::Occupied
                } else if free >= unknown {
                    Cell::Free
                } else {
                    Cell::Unknown
                }
            };
            out.push(cell);
        }
    }
    let m = src.meta();
    let scale = side as f64 / size as f64;
    let origin = m.origin.compose(&Pose2::new(
        x0 as f64 * m.resolution,
        y0 as f64 * m.resolution,
        0.0,
    ));
    let meta = GridMeta::new(size, size, m.resolution * scale, origin);
    TrinaryGrid::from_vec(meta, out).unwrap_or_else(|| TrinaryGrid::new(meta, Cell::Unknown))
}

/// The square window `(x0, y0, side)` of a `w×h` (rotated) canvas that `draw` picks.
fn window(w: i64, h: i64, draw: &AugmentDraw, size: usize, native: bool) -> (i64, i64, usize) {
    let side = if native {
        size as i64
    } else {
        ((draw.crop * w.max(h) as f64).round() as i64).max(1)
    };
    // Offsets range over every position where the window covers the canvas as much as it can.
    let pick = |len: i64, t: f64| {
        let (lo, hi) = ((len - side).min(0), (len - side).max(0));
        lo + ((hi - lo) as f64 * t.clamp(0.0, 1.0)).round() as i64
    };
    (pick(w, draw.u), pick(h, draw.v), side as usize)
}

/// Apply one drawn augmentation to a grid: a crop of `draw.crop` of the longer side resized to
/// `size`, or with `native` a `size`-cell window at the grid's own resolution.
pub fn apply(src: &TrinaryGrid, draw: &AugmentDraw, size: usize, native: bool) -> TrinaryGrid {
    let rotated = if draw.angle == 0.0 {
        src.clone()
    } else {
        rotate(src, draw.angle)
    };
    let (x0, y0, side) = window(
        rotated.width() as i64,
        rotated.height() as i64,
        draw,
        size,
        native,
    );
    crop_resize(&rotated, x0, y0, side, size)
}

/// [`apply`] for a value channel beside a map (the time channel, NaN = never observed): the
/// same rotation and window, nearest neighbour, and when shrinking the smallest value of each
/// box (the earliest observation of what the box shows).
pub fn apply_values(src: &ProbGrid, draw: &AugmentDraw, size: usize, native: bool) -> ProbGrid {
    let rotated = if draw.angle == 0.0 {
        src.clone()
    } else {
        rotate_with(src, draw.angle, f32::NAN)
    };
    let (x0, y0, side) = window(
        rotated.width() as i64,
        rotated.height() as i64,
        draw,
        size,
        native,
    );
    let at = |x: i64, y: i64| rotated.get_i(x, y).copied().unwrap_or(f32::NAN);
    let mut out = Vec::with_capacity(size * size);
    for oy in 0..size {
        for ox in 0..size {
            let v = if side <= size {
                at(x0 + nearest(ox, side, size), y0 + nearest(oy, side, size))
            } else {
                let (bx0, bx1) = source_box(ox, side, size);
                let (by0, by1) = source_box(oy, side, size);
                (by0..by1)
                    .flat_map(|by| (bx0..bx1).map(move |bx| (bx, by)))
                    .map(|(bx, by)| at(x0 + bx as i64, y0 + by as i64))
                    .filter(|v| !v.is_nan())
                    .fold(f32::NAN, f32::min)
            };
            out.push(v);
        }
    }
    let m = rotated.meta();
    let origin = m.origin.compose(&Pose2::new(
        x0 as f64 * m.resolution,
        y0 as f64 * m.resolution,
        0.0,
    ));
    let meta = GridMeta::new(size, size, m.resolution * side as f64 / size as f64, origin);
    Grid::from_vec(meta, out).unwrap_or_else(|| Grid::new(meta, f32::NAN))
}

/// Apply the same augmentation to an erroneous map and its clean partner. They must share one
/// grid geometry (same frame), otherwise the pair would not stay aligned.
pub fn apply_pair(
    erroneous: &TrinaryGrid,
    clean: &TrinaryGrid,
    draw: &AugmentDraw,
    size: usize,
    native: bool,
) -> Result<(TrinaryGrid, TrinaryGrid), AgentError> {
    let (a, b) = (erroneous.meta(), clean.meta());
    if a.width != b.width || a.height != b.height || (a.resolution - b.resolution).abs() > 1e-12 {
        return Err(AgentError::FrameMismatch(format!(
            "erroneous {}×{} @ {} m vs clean {}×{} @ {} m",
            a.width, a.height, a.resolution, b.width, b.height, b.resolution
        )));
    }
    Ok((
        apply(erroneous, draw, size, native),
        apply(clean, draw, size, native),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn grid_from(w: usize, h: usize, f: impl Fn(usize, usize) -> Cell) -> TrinaryGrid {
        let meta = GridMeta::new(w, h, 0.05, Pose2::new(1.0, 2.0, 0.0));
        let data = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y))
            .collect();
        TrinaryGrid::from_vec(meta, data).unwrap()
    }

    #[test]
    fn quarter_turn_is_exact_and_keeps_world_geometry() {
        let g = grid_from(4, 2, |x, y| {
            if (x, y) == (3, 0) {
                Cell::Occupied
            } else {
                Cell::Free
            }
        });
        let r = rotate(&g, std::f64::consts::FRAC_PI_2);
        assert_eq!((r.width(), r.height()), (2, 4));
        // Counter-clockwise: the bottom-right cell moves to the top-right.
        assert_eq!(r.get(1, 3), Some(&Cell::Occupied));
        assert_eq!(r.counts(), (0, 7, 1));
        // The rotated cell keeps its world position (the canvas frame is rotated back).
        let (wx, wy) = g.meta().cell_center(3, 0);
        let (rx, ry) = r.meta().cell_center(1, 3);
        assert!(
            (wx - rx).abs() < 1e-9 && (wy - ry).abs() < 1e-9,
            "{wx},{wy} vs {rx},{ry}"
        );
    }

    #[test]
    fn rotation_by_45_degrees_grows_canvas_and_fills_unknown() {
        let g = grid_from(10, 10, |_, _| Cell::Free);
        let r = rotate(&g, std::f64::consts::FRAC_PI_4);
        assert_eq!((r.width(), r.height()), (15, 15));
        let (u, f, o) = r.counts();
        assert_eq!(o, 0);
        // Lattice count of cell centres inside the rotated 10 × 10 square: 112 (area 100).
        assert!(u > 0 && (100..=115).contains(&f), "free {f}");
        assert_eq!(r.get(0, 0), Some(&Cell::Unknown));
        assert_eq!(r.get(7, 7), Some(&Cell::Free));
    }

    #[test]
    fn downscale_keeps_thin_walls_and_takes_majority_otherwise() {
        // 8×8: one-cell wall at x = 5, unknown in the top half of the left side.
        let g = grid_from(8, 8, |x, y| {
            if x == 5 {
                Cell::Occupied
            } else if x < 4 && y >= 4 {
                Cell::Unknown
            } else {
                Cell::Free
            }
        });
        let s = crop_resize(&g, 0, 0, 8, 4);
        let row = |y: usize| (0..4).map(|x| *s.get(x, y).unwrap()).collect::<Vec<_>>();
        use Cell::*;
        assert_eq!(row(0), vec![Free, Free, Occupied, Free]);
        assert_eq!(row(3), vec![Unknown, Unknown, Occupied, Free]);
        assert!((s.resolution() - 0.1).abs() < 1e-12);
        // Upscale by 2 is nearest neighbour: every source cell becomes a 2×2 block.
        let u = crop_resize(&g, 0, 0, 8, 16);
        assert_eq!(u.get(10, 0), Some(&Occupied));
        assert_eq!(u.get(11, 15), Some(&Occupied));
        assert_eq!(u.get(12, 0), Some(&Free));
        // Outside the source is unknown.
        let o = crop_resize(&g, -4, 0, 8, 8);
        assert_eq!(o.get(0, 0), Some(&Unknown));
        assert_eq!(o.get(4, 0), Some(&Free));
    }

    #[test]
    fn pair_stays_aligned_under_random_augmentation() {
        let clean = grid_from(40, 30, |x, y| {
            if x == 0 || y == 0 || x == 39 || y == 29 || (x == 20 && y < 20) {
                Cell::Occupied
            } else {
                Cell::Free
            }
        });
        // The "erroneous" map: clean with the right half unknown.
        let err = grid_from(40, 30, |x, y| {
            if x > 25 {
                Cell::Unknown
            } else {
                *clean.get(x, y).unwrap()
            }
        });
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..5 {
            let d = AugmentDraw::sample(&AugmentParams::default(), &mut rng);
            let (a, b) = apply_pair(&err, &clean, &d, 32, false).unwrap();
            assert_eq!((a.width(), b.height()), (32, 32));
            // Wherever the erroneous map knows a cell it agrees with the clean map.
            let mut known = 0;
            for (ca, cb) in a.data().iter().zip(b.data()) {
                if *ca != Cell::Unknown {
                    known += 1;
                    assert!(*cb != Cell::Unknown, "draw {d:?}");
                }
            }
            assert!(known > 0);
        }
        // A value channel (NaN where the map is unknown) follows the map cell for cell.
        let time = ProbGrid::from_vec(
            *err.meta(),
            err.data()
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    if *c == Cell::Unknown {
                        f32::NAN
                    } else {
                        i as f32
                    }
                })
                .collect(),
        )
        .unwrap();
        for native in [false, true] {
            for _ in 0..5 {
                let d = AugmentDraw::sample(&AugmentParams::default(), &mut rng);
                let a = apply(&err, &d, 32, native);
                let t = apply_values(&time, &d, 32, native);
                assert_eq!(t.meta(), a.meta());
                let (mut seen, mut both) = (0, 0);
                for (ca, tv) in a.data().iter().zip(t.data()) {
                    seen += (*ca != Cell::Unknown) as usize;
                    both += (*ca != Cell::Unknown && !tv.is_nan()) as usize;
                }
                assert_eq!(seen, both, "every known cell has a time, draw {d:?}");
            }
        }
        let small = grid_from(3, 3, |_, _| Cell::Free);
        assert!(apply_pair(&small, &clean, &AugmentDraw::IDENTITY, 8, false).is_err());
        let p = AugmentParams {
            crop_min: 0.9,
            crop_max: 0.5,
            ..AugmentParams::default()
        };
        assert!(p.validate().unwrap_err().to_string().contains("crop_min"));
    }

    #[test]
    fn native_crop_keeps_resolution_and_cells() {
        // A 60×50 map with a wall column at x = 30; a native 16-cell window is a plain copy.
        let g = grid_from(
            60,
            50,
            |x, _| {
                if x == 30 { Cell::Occupied } else { Cell::Free }
            },
        );
        let draw = AugmentDraw {
            angle: 0.0,
            crop: 0.3,
            u: 0.5,
            v: 0.0,
        };
        let t = apply(&g, &draw, 16, true);
        assert_eq!((t.width(), t.height()), (16, 16));
        assert!((t.resolution() - 0.05).abs() < 1e-12);
        // u = 0.5 puts the window at x0 = round(44 · 0.5) = 22, so the wall is column 8.
        for y in 0..16 {
            for x in 0..16 {
                let want = if x == 8 { Cell::Occupied } else { Cell::Free };
                assert_eq!(t.get(x, y), Some(&want), "({x}, {y})");
            }
        }
        // The same draw without `native` resizes 30% of the longer side (18 cells) to 16.
        let r = apply(&g, &draw, 16, false);
        assert!((r.resolution() - 0.05 * 18.0 / 16.0).abs() < 1e-12);
    }
}
