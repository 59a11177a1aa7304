//! KITTI velodyne `.bin` clouds.
use std::path::Path;

use super::{CloudError, fmt_err};
use crate::lidar3d::Point;

/// KITTI velodyne: little-endian `f32` records `x y z reflectance`.
pub fn parse_kitti_bin(bytes: &[u8], path: &Path) -> Result<Vec<Point>, CloudError> {
    if !bytes.len().is_multiple_of(16) {
        return Err(fmt_err(
            path,
            format!(
                "KITTI .bin size {} is not a multiple of 16 bytes (float32 x, y, z, reflectance); file truncated?",
                bytes.len()
            ),
        ));
    }
    Ok(bytes
        .chunks_exact(16)
        .map(|c| {
            let f = |o: usize| f32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect())
}

/// Writes a KITTI `.bin` (reflectance 0).
pub fn kitti_bin_bytes(points: &[Point]) -> Vec<u8> {
    let mut out = Vec::with_capacity(points.len() * 16);
    for p in points {
        for v in [p[0], p[1], p[2], 0.0] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}
