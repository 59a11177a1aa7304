//! Structural similarity (Wang et al. 2004) of two maps drawn in the map_saver palette (free
//! 254, occupied 0, unknown 205), as the GAN-SLAM paper compares simulated with real maps:
//! an 11 × 11 Gaussian window (σ = 1.5), C1 = (0.01·255)², C2 = (0.03·255)², the mean of the
//! SSIM map over every window that lies inside the grid.
use crate::TrinaryGrid;

const RADIUS: usize = 5;
const SIGMA: f64 = 1.5;

fn kernel() -> [f64; 2 * RADIUS + 1] {
    let mut k = [0.0; 2 * RADIUS + 1];
    for (i, v) in k.iter_mut().enumerate() {
        let d = i as f64 - RADIUS as f64;
        *v = (-d * d / (2.0 * SIGMA * SIGMA)).exp();
    }
    let s: f64 = k.iter().sum();
    k.map(|v| v / s)
}

/// Gaussian filter of a `w×h` image, valid part only (`(w−10)×(h−10)`), rows then columns.
fn blur(img: &[f64], w: usize, h: usize) -> Vec<f64> {
    let k = kernel();
    let (vw, vh) = (w - 2 * RADIUS, h - 2 * RADIUS);
    let mut rows = vec![0.0; vw * h];
    for y in 0..h {
        for x in 0..vw {
            rows[y * vw + x] = (0..k.len()).map(|i| k[i] * img[y * w + x + i]).sum();
        }
    }
    let mut out = vec![0.0; vw * vh];
    for y in 0..vh {
        for x in 0..vw {
            out[y * vw + x] = (0..k.len()).map(|i| k[i] * rows[(y + i) * vw + x]).sum();
        }
    }
    out
}

/// SSIM of two maps of the same size (`None` if the sizes differ or a side is under 11 cells).
pub fn ssim(a: &TrinaryGrid, b: &TrinaryGrid) -> Option<f64> {
    ssim_where(a, b, |_, _| true)
}

/// SSIM averaged only over the windows centred on a cell `a` knows: two maps mostly unknown
/// around a building score near 1 on the whole image whatever their content, so a real map
/// is compared where it says something (`None` also if no window qualifies).
pub fn ssim_known(a: &TrinaryGrid, b: &TrinaryGrid) -> Option<f64> {
    ssim_where(a, b, |x, y| {
        a.get(x, y).is_some_and(|c| *c != crate::Cell::Unknown)
    })
}

/// The mean SSIM over the windows whose centre cell `(x, y)` passes `keep`.
fn ssim_where(
    a: &TrinaryGrid,
    b: &TrinaryGrid,
    keep: impl Fn(usize, usize) -> bool,
) -> Option<f64> {
    let (w, h) = (a.width(), a.height());
    if (w, h) != (b.width(), b.height()) || w <= 2 * RADIUS || h <= 2 * RADIUS {
        return None;
    }
    let grey =
        |g: &TrinaryGrid| -> Vec<f64> { g.data().iter().map(|c| c.to_pgm() as f64).collect() };
    let (x, y) = (grey(a), grey(b));
    let prod = |p: &[f64], q: &[f64]| -> Vec<f64> { p.iter().zip(q).map(|(u, v)| u * v).collect() };
    let (mx, my) = (blur(&x, w, h), blur(&y, w, h));
    let (sxx, syy, sxy) = (
        blur(&prod(&x, &x), w, h),
        blur(&prod(&y, &y), w, h),
        blur(&prod(&x, &y), w, h),
    );
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let vw = w - 2 * RADIUS;
    let kept: Vec<usize> = (0..mx.len())
        .filter(|i| keep(i % vw + RADIUS, i / vw + RADIUS))
        .collect();
    if kept.is_empty() {
        return None;
    }
    let sum: f64 = kept
        .iter()
        .map(|&i| {
            let (ux, uy) = (mx[i], my[i]);
            let (vx, vy, cxy) = (sxx[i] - ux * ux, syy[i] - uy * uy, sxy[i] - ux * uy);
            ((2.0 * ux * uy + c1) * (2.0 * cxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
        })
        .sum();
    Some(sum / kept.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Cell, GridMeta, Pose2};

    fn room(w: usize, h: usize, wall_x: usize) -> TrinaryGrid {
        let meta = GridMeta::new(w, h, 0.05, Pose2::default());
        let data = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x == 0 || y == 0 || x == w - 1 || y == h - 1 || x == wall_x {
                    Cell::Occupied
                } else if x > wall_x + 10 {
                    Cell::Unknown
                } else {
                    Cell::Free
                }
            })
            .collect();
        TrinaryGrid::from_vec(meta, data).unwrap()
    }

    #[test]
    fn identical_maps_score_one_and_differences_score_less() {
        let a = room(60, 40, 20);
        assert!((ssim(&a, &a).unwrap() - 1.0).abs() < 1e-12);
        let near = ssim(&a, &room(60, 40, 21)).unwrap();
        let far = ssim(&a, &room(60, 40, 35)).unwrap();
        assert!(near < 1.0 && far < near, "near {near} far {far}");
        assert!(ssim(&a, &room(61, 40, 20)).is_none());
        assert!(ssim(&room(10, 40, 3), &room(10, 40, 3)).is_none());
        // Over the known part only, an empty map scores lower than on the whole image.
        let empty = TrinaryGrid::new(*a.meta(), Cell::Unknown);
        let (whole, known) = (ssim(&a, &empty).unwrap(), ssim_known(&a, &empty).unwrap());
        assert!(known < whole, "known {known} whole {whole}");
        assert!((ssim_known(&a, &a).unwrap() - 1.0).abs() < 1e-12);
    }
}
