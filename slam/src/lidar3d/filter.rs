//! DLO's preprocessing: drop non-finite points, remove the crop cube around the sensor, voxelise.

use super::Point;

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
pub fn voxel_grid(points: &[Point], leaf: f64) -> Vec<Point> {
    let finite = points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
    if leaf <= 0.0 || !leaf.is_finite() {
        return finite.copied().collect();
    }
    let inv = 1.0 / leaf;
    // 21 bits per axis: ±2^20 voxels, i.e. ±262 km at 0.25 m; farther points are clamped.
    const B: i64 = 1 << 20;
    let key = |p: &Point| -> u64 {
        let k = |v: f32| ((v as f64 * inv).floor() as i64).clamp(-B, B - 1) + B;
        ((k(p[0]) as u64) << 42) | ((k(p[1]) as u64) << 21) | k(p[2]) as u64
    };
    let mut keyed: Vec<(u64, Point)> = finite.map(|p| (key(p), *p)).collect();
    keyed.sort_unstable_by_key(|kp| kp.0);
    let mut out = Vec::new();
    let mut i = 0;
    while i < keyed.len() {
        let k = keyed[i].0;
        let mut s = [0f64; 3];
        let mut n = 0usize;
        while i < keyed.len() && keyed[i].0 == k {
            for (a, v) in s.iter_mut().zip(keyed[i].1) {
                *a += v as f64;
            }
            n += 1;
            i += 1;
        }
        out.push([
            (s[0] / n as f64) as f32,
            (s[1] / n as f64) as f32,
            (s[2] / n as f64) as f32,
        ]);
    }
    out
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
