//! RGB PNG previews of trinary maps with trajectories and points drawn over them.
use std::path::Path;

use image::ExtendedColorType;

use super::{MapIoError, pixels, write_atomic};
use crate::{Cell, TrinaryGrid};

/// Something drawn over a preview, in world coordinates (metres).
#[derive(Clone, Debug, PartialEq)]
pub enum Overlay {
    /// Connected line segments, one pixel wide.
    Polyline {
        points: Vec<(f64, f64)>,
        color: [u8; 3],
    },
    /// Filled discs of `radius` pixels (0 = single pixel).
    Points {
        points: Vec<(f64, f64)>,
        color: [u8; 3],
        radius: u32,
    },
}

/// Write an RGB PNG of `grid` (free white, occupied black, unknown grey 205, top row first) with
/// `overlays` drawn in order; points outside the map are clipped. Written atomically.
pub fn write_png_preview(
    path: impl AsRef<Path>,
    grid: &TrinaryGrid,
    overlays: &[Overlay],
) -> Result<(), MapIoError> {
    write_png_preview_scaled(path, grid, overlays, 1)
}

/// As [`write_png_preview`], each cell drawn as `scale × scale` pixels (1..=16) so that
/// trajectories stay readable on small maps; overlays are drawn at the scaled resolution.
pub fn write_png_preview_scaled(
    path: impl AsRef<Path>,
    grid: &TrinaryGrid,
    overlays: &[Overlay],
    scale: u32,
) -> Result<(), MapIoError> {
    let path = path.as_ref();
    if !(1..=16).contains(&scale) {
        return Err(MapIoError::invalid(
            path,
            format!("preview scale must be 1..=16 pixels per cell, not {scale}"),
        ));
    }
    let s = scale as usize;
    let (gw, gh) = (grid.width(), grid.height());
    if gw == 0 || gh == 0 {
        return Err(MapIoError::invalid(path, "cannot preview an empty map"));
    }
    let (w, h) = (gw * s, gh * s);
    let mut canvas = Canvas {
        w,
        h,
        rgb: Vec::with_capacity(w * h * 3),
    };
    for row in grid.rows_top_down() {
        let line: Vec<u8> = row
            .iter()
            .flat_map(|c| {
                let g = match c {
                    Cell::Free => 255,
                    Cell::Occupied => 0,
                    Cell::Unknown => 205,
                };
                std::iter::repeat_n(g, 3 * s)
            })
            .collect();
        for _ in 0..s {
            canvas.rgb.extend_from_slice(&line);
        }
    }
    let meta = grid.meta();
    // World → continuous pixel coordinates (x right, y down from the top edge).
    let to_px = |&(x, y): &(f64, f64)| {
        let (fx, fy) = meta.world_to_grid(x, y);
        (fx * s as f64, (gh as f64 - fy) * s as f64)
    };
    for o in overlays {
        match o {
            Overlay::Polyline { points, color } => {
                for seg in points.windows(2) {
                    canvas.line(to_px(&seg[0]), to_px(&seg[1]), *color);
                }
                if points.len() == 1 {
                    canvas.disc(to_px(&points[0]), 0, *color);
                }
            }
            Overlay::Points {
                points,
                color,
                radius,
            } => {
                for p in points {
                    canvas.disc(to_px(p), *radius, *color);
                }
            }
        }
    }
    let bytes = pixels::encode_png(path, w, h, ExtendedColorType::Rgb8, &canvas.rgb)?;
    write_atomic(path, &bytes).map_err(|e| MapIoError::io("cannot write", path, e))
}

struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn disc(&mut self, (x, y): (f64, f64), r: u32, c: [u8; 3]) {
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        let (cx, cy, r) = (x.floor() as i64, y.floor() as i64, i64::from(r));
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }

    /// Bresenham between pixel centres, after clipping the segment to the canvas (so a far-off
    /// point costs nothing).
    fn line(&mut self, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
        let Some((a, b)) = clip(
            a,
            b,
            (-1.0, -1.0),
            (self.w as f64 + 1.0, self.h as f64 + 1.0),
        ) else {
            return;
        };
        let (x0, y0) = (a.0.floor() as i64, a.1.floor() as i64);
        let (x1, y1) = (b.0.floor() as i64, b.1.floor() as i64);
        crate::line_cells((x0, y0), (x1, y1), |x, y| self.put(x, y, c));
    }
}

/// Liang–Barsky clipping of segment a–b to the box [lo, hi].
fn clip(
    a: (f64, f64),
    b: (f64, f64),
    lo: (f64, f64),
    hi: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - lo.0),
        (dx, hi.0 - a.0),
        (-dy, a.1 - lo.1),
        (dy, hi.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then_some({
        (
            (a.0 + t0 * dx, a.1 + t0 * dy),
            (a.0 + t1 * dx, a.1 + t1 * dy),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Grid, GridMeta, Pose2};

    #[test]
    fn polyline_is_drawn_in_world_coordinates_with_row_flip() {
        let dir = tempfile::tempdir().unwrap();
        let meta = GridMeta::new(10, 5, 0.5, Pose2::new(-1.0, 0.0, 0.0));
        let grid = Grid::new(meta, Cell::Free);
        let p = dir.path().join("p.png");
        // A horizontal line along world y = 0.25 (bottom grid row = last image row), x -1..4.
        let red = [255, 0, 0];
        let overlays = [
            Overlay::Polyline {
                points: vec![(-0.9, 0.25), (3.9, 0.25)],
                color: red,
            },
            Overlay::Points {
                points: vec![(100.0, 100.0)],
                color: red,
                radius: 3,
            },
        ];
        write_png_preview(&p, &grid, &overlays).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!((img.width(), img.height()), (10, 5));
        for x in 0..10 {
            assert_eq!(img.get_pixel(x, 4).0, red, "bottom row pixel {x}");
            assert_eq!(img.get_pixel(x, 3).0, [255, 255, 255]);
        }
    }

    #[test]
    fn scaled_preview_repeats_cells_and_scales_overlays() {
        let dir = tempfile::tempdir().unwrap();
        let meta = GridMeta::new(3, 2, 1.0, Pose2::default());
        let mut grid = Grid::new(meta, Cell::Free);
        grid.set(0, 1, Cell::Occupied); // top-left cell
        let p = dir.path().join("s.png");
        let green = [0, 255, 0];
        let dot = Overlay::Points {
            points: vec![(2.5, 0.5)],
            color: green,
            radius: 0,
        };
        write_png_preview_scaled(&p, &grid, &[dot], 4).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!((img.width(), img.height()), (12, 8));
        assert_eq!(img.get_pixel(3, 3).0, [0, 0, 0]);
        assert_eq!(img.get_pixel(4, 3).0, [255, 255, 255]);
        // World (2.5, 0.5) → scaled pixel (10, 6).
        assert_eq!(img.get_pixel(10, 6).0, green);
        assert!(write_png_preview_scaled(&p, &grid, &[], 0).is_err());
    }

    #[test]
    fn clip_drops_segments_outside() {
        assert!(clip((-10.0, -10.0), (-5.0, -20.0), (0.0, 0.0), (4.0, 4.0)).is_none());
        let (a, b) = clip((-2.0, 2.0), (6.0, 2.0), (0.0, 0.0), (4.0, 4.0)).unwrap();
        assert_eq!((a, b), ((0.0, 2.0), (4.0, 2.0)));
    }
}
