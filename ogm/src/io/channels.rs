//! Per-cell channels written beside a trinary map: the time channel.
//!
//! A map's time channel says when each cell was first observed, as a fraction of the run
//! (0 = the first scan, 1 = the last; NaN = never observed). Drift grows with time, so of two
//! conflicting walls the earlier one is nearer the truth. The simulator and `ganslam map` both
//! write it, as an 8-bit grey PNG of the map's size, top row first:
//!
//! * pixel 0: never observed;
//! * pixel 1 + round(254·t): first observed at fraction `t` of the run.
//!
//! In a dataset the channel of `testA/x.png` is `testA_time/x.png`; beside a map file
//! `m.pgm` it is `m.time.png`.
use std::path::{Path, PathBuf};

use image::ExtendedColorType;

use super::MapIoError;
use super::pixels;
use crate::{Grid, GridMeta, ProbGrid, check_cells};

/// Suffix of a dataset folder's time-channel sibling (`testA` → `testA_time`).
pub const TIME_DIR_SUFFIX: &str = "_time";

/// The time channel of a dataset image: `DATA/testA/x.png` → `DATA/testA_time/x.png`
/// (`None` for a path without a folder or file name).
pub fn time_in_dataset(image: &Path) -> Option<PathBuf> {
    let dir = image.parent()?;
    let mut sibling = dir.file_name()?.to_os_string();
    sibling.push(TIME_DIR_SUFFIX);
    Some(dir.with_file_name(sibling).join(image.file_name()?))
}

/// The time channel beside a map file: `maps/m.pgm` → `maps/m.time.png`.
pub fn time_path_for(map_image: &Path) -> PathBuf {
    map_image.with_extension("time.png")
}

/// The time channel's pixel of `t` (NaN → 0, "never observed"; `t` is clamped to [0, 1]).
pub fn time_to_pixel(t: f32) -> u8 {
    if t.is_nan() {
        0
    } else {
        1 + (254.0 * t.clamp(0.0, 1.0)).round() as u8
    }
}

/// The time of a pixel of the channel (0 → NaN).
pub fn pixel_to_time(p: u8) -> f32 {
    if p == 0 {
        f32::NAN
    } else {
        (p - 1) as f32 / 254.0
    }
}

/// Encode a time grid as the channel PNG (top row first); `path` only names errors.
pub fn encode_time_png(path: &Path, grid: &ProbGrid) -> Result<Vec<u8>, MapIoError> {
    let mut px = Vec::with_capacity(grid.width() * grid.height());
    for r in (0..grid.height()).rev() {
        let row = &grid.data()[r * grid.width()..(r + 1) * grid.width()];
        px.extend(row.iter().map(|&t| time_to_pixel(t)));
    }
    pixels::encode_png(
        path,
        grid.width(),
        grid.height(),
        ExtendedColorType::L8,
        &px,
    )
}

/// Read a time-channel PNG into a grid with `meta`'s geometry, whose size it must have.
pub fn load_time_png(path: &Path, meta: &GridMeta) -> Result<ProbGrid, MapIoError> {
    let bytes = std::fs::read(path).map_err(|source| MapIoError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    let (w, h, data) = decode_time_png(path, &bytes)?;
    if (w, h) != (meta.width, meta.height) {
        return Err(MapIoError::invalid(
            path,
            format!(
                "time channel is {w}×{h} pixels, but its map is {}×{}",
                meta.width, meta.height
            ),
        ));
    }
    // Image rows run top down, grid rows bottom up.
    let mut cells = Vec::with_capacity(w * h);
    for r in (0..h).rev() {
        cells.extend_from_slice(&data[r * w..(r + 1) * w]);
    }
    Grid::from_vec(*meta, cells)
        .ok_or_else(|| MapIoError::invalid(path, "time channel does not fit its map"))
}

/// Decode a time-channel image: `(width, height, times top row first)`. Any grey or colour
/// image decodes; its first channel is read as the pixel value (8-bit images as is, 16-bit
/// ones scaled to 8 bits).
pub fn decode_time_png(path: &Path, bytes: &[u8]) -> Result<(usize, usize, Vec<f32>), MapIoError> {
    let px = pixels::decode(path, bytes)?;
    check_cells(px.width as f64, px.height as f64).map_err(|m| MapIoError::invalid(path, m))?;
    let scale = |v: u16| -> u8 {
        if px.max <= 255 {
            v.min(255) as u8
        } else {
            ((v as u32 * 255 + px.max as u32 / 2) / px.max as u32) as u8
        }
    };
    let data = px.data.iter().map(|p| pixel_to_time(scale(p[0]))).collect();
    Ok((px.width, px.height, data))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose2;

    #[test]
    fn pixels_round_trip_within_half_a_step() {
        assert_eq!(time_to_pixel(f32::NAN), 0);
        assert_eq!(time_to_pixel(0.0), 1);
        assert_eq!(time_to_pixel(1.0), 255);
        assert_eq!(time_to_pixel(7.0), 255);
        assert!(pixel_to_time(0).is_nan());
        for k in 0..=100 {
            let t = k as f32 / 100.0;
            assert!((pixel_to_time(time_to_pixel(t)) - t).abs() <= 0.5 / 254.0 + 1e-6);
        }
    }

    #[test]
    fn channel_png_round_trips_and_checks_its_size() {
        let meta = GridMeta::new(3, 2, 0.05, Pose2::default());
        let g = ProbGrid::from_vec(meta, vec![0.0, 0.5, f32::NAN, 1.0, 0.25, 0.75]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.time.png");
        std::fs::write(&p, encode_time_png(&p, &g).unwrap()).unwrap();
        let back = load_time_png(&p, &meta).unwrap();
        for (a, b) in g.data().iter().zip(back.data()) {
            assert!(
                a.is_nan() && b.is_nan() || (a - b).abs() < 0.003,
                "{a} vs {b}"
            );
        }
        let other = GridMeta::new(2, 3, 0.05, Pose2::default());
        let e = load_time_png(&p, &other).unwrap_err().to_string();
        assert!(e.contains("m.time.png") && e.contains("3×2"), "{e}");
        assert_eq!(
            time_path_for(Path::new("a/m.pgm")),
            Path::new("a/m.time.png")
        );
    }
}
