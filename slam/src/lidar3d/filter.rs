//! DLO's preprocessing: drop non-finite points, remove the crop cube around the sensor, voxelise.

use super::Point;
use super::keymap::KeyMap;

/// Removes non-finite points and every point inside the axis-aligned cube of half-size `half`
/// around the sensor (PCL `CropBox`, `setNegative(true)`, min −s, max +s, as DLO): a point is
/// removed iff |x| ≤ s, |y| ≤ s and |z| ≤ s (the L∞ norm, not the Euclidean one).
/// `half <= 0` only drops non-finite points.
pub fn crop_box(points: &[Point], half: f32) -> Vec<Point> {
    points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .filter(|p| !(half > 0.0 && p[0].abs() <= half && p[1].abs() <= half && p[2].abs() <= half))
        .copied()
        .collect()
}

/// Voxel grid: one point per occupied voxel of edge `leaf`, the centroid of its points (PCL
/// `VoxelGrid`). The output is ordered by voxel key, so the same input gives the same bytes.
/// Non-finite points are dropped; `leaf <= 0` returns the finite points unchanged.
///
/// Points are accumulated in a hash map and only the occupied voxels are sorted: a sweep has
/// ~4–10 points per voxel, so this sorts a few thousand keys instead of every point.
pub fn voxel_grid(points: &[Point], leaf: f64) -> Vec<Point> {
    let finite = points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
    if leaf <= 0.0 || !leaf.is_finite() {
        return finite.copied().collect();
    }
    let inv = 1.0 / leaf;
    let mut slot_of: KeyMap<u32> = KeyMap::default();
    slot_of.reserve(points.len() / 4);
    // (key, coordinate sums, count) per occupied voxel, in order of first appearance.
    let mut voxels: Vec<(u64, [f64; 3], u32)> = Vec::with_capacity(points.len() / 4);
    for p in finite {
        let key = voxel_key(p, inv);
        let slot = *slot_of.entry(key).or_insert_with(|| {
            voxels.push((key, [0.0; 3], 0));
            (voxels.len() - 1) as u32
        });
        let v = &mut voxels[slot as usize];
        for (a, c) in v.1.iter_mut().zip(p) {
            *a += *c as f64;
        }
        v.2 += 1;
    }
    voxels.sort_unstable_by_key(|v| v.0);
    voxels
        .iter()
        .map(|(_, s, n)| {
            let n = *n as f64;
            [(s[0] / n) as f32, (s[1] / n) as f32, (s[2] / n) as f32]
        })
        .collect()
}

/// 21 bits per axis: ±2^20 voxels, i.e. ±262 km at 0.25 m; farther points are clamped.
fn voxel_key(p: &Point, inv: f64) -> u64 {
    const B: i64 = 1 << 20;
    let k = |v: f32| {
        // floor() without the libm call (the baseline target has no SSE4.1 rounding); exact
        // for |f| < 2^53, and the `as` cast saturates beyond, where the clamp applies anyway.
        let f = v as f64 * inv;
        let t = f as i64;
        let fl = if (t as f64) > f { t - 1 } else { t };
        fl.clamp(-B, B - 1) + B
    };
    ((k(p[0]) as u64) << 42) | ((k(p[1]) as u64) << 21) | k(p[2]) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_is_a_cube_not_a_sphere() {
        let pts = [
            [0.9, 0.9, 0.9],  // L2 1.56 but inside the cube: removed
            [1.0, -1.0, 1.0], // on the boundary: removed (≤)
            [1.01, 0.0, 0.0], // outside in x: kept
            [0.0, 0.0, -1.5], // outside in z: kept
            [f32::NAN, 5.0, 0.0],
        ];
        let kept = crop_box(&pts, 1.0);
        assert_eq!(kept, vec![[1.01, 0.0, 0.0], [0.0, 0.0, -1.5]]);
    }

    #[test]
    fn voxel_centroids() {
        let pts = [
            [0.1, 0.1, 0.1],
            [0.2, 0.2, 0.0],
            [0.3, 0.0, 0.2],
            [-0.1, 0.0, 0.0], // its own voxel (x floor -1)
            [0.6, 0.1, 0.1],  // x voxel 2 at leaf 0.25
        ];
        let v = voxel_grid(&pts, 0.25);
        assert_eq!(v.len(), 4);
        assert!(v.contains(&[-0.1, 0.0, 0.0]));
        assert!(v.contains(&[0.6, 0.1, 0.1]));
        // (0.1,0.1,0.1) and (0.2,0.2,0.0) share voxel (0,0,0); (0.3,0,0.2) is voxel (1,0,0).
        let c = v
            .iter()
            .find(|p| (p[0] - 0.15).abs() < 1e-6)
            .copied()
            .unwrap();
        assert!((c[1] - 0.15).abs() < 1e-6 && (c[2] - 0.05).abs() < 1e-6);
        let v2 = voxel_grid(&pts, 1.0);
        assert_eq!(v2.len(), 2);
    }
}
