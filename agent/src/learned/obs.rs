//! The learned agent's observation: heading-up crops of the observed map around the robot's
//! estimated pose, as HouseExpo's gym environment gives its PPO agent, at two scales.
//!
//! HouseExpo crops one 4 m window; with an 8 m laser the robot would then be blind to most of
//! what it has mapped, so a second, coarse channel pair shows a wider window as fractions
//! (known, occupied) of the cells under each pixel. Tensor values follow the project's
//! encoding: free +1, occupied −1, unknown 0.
use ogm::{Cell, Pose2, TrinaryGrid};
use serde::{Deserialize, Serialize};

/// Observation geometry (stored with every trained policy).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsConfig {
    /// Side of each channel in pixels (square, robot at the centre, heading up).
    pub size: usize,
    /// Fine channel pixel size, metres.
    pub fine_m: f64,
    /// Coarse channels pixel size, metres.
    pub coarse_m: f64,
    /// Sample points per pixel side (fine: occupied wins over free over unknown; coarse:
    /// fractions over the samples).
    pub fine_samples: usize,
    pub coarse_samples: usize,
}

impl Default for ObsConfig {
    fn default() -> Self {
        ObsConfig {
            size: 32,
            fine_m: 0.1,
            coarse_m: 0.5,
            fine_samples: 2,
            coarse_samples: 5,
        }
    }
}

/// Channels: fine class (+1/−1/0), coarse known fraction, coarse occupied fraction.
pub const CHANNELS: usize = 3;

impl ObsConfig {
    pub fn len(&self) -> usize {
        CHANNELS * self.size * self.size
    }

    pub fn is_empty(&self) -> bool {
        self.size == 0
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(4..=256).contains(&self.size) || !self.size.is_multiple_of(4) {
            return Err(format!(
                "obs.size must be a multiple of 4 in 4..=256, got {}",
                self.size
            ));
        }
        for (k, v) in [("obs.fine_m", self.fine_m), ("obs.coarse_m", self.coarse_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{k} must be > 0, got {v}"));
            }
        }
        for (k, v) in [
            ("obs.fine_samples", self.fine_samples),
            ("obs.coarse_samples", self.coarse_samples),
        ] {
            if !(1..=16).contains(&v) {
                return Err(format!("{k} must be in 1..=16, got {v}"));
            }
        }
        Ok(())
    }
}

/// Write the observation of `map` seen from `pose` into `out` (`CHANNELS × size × size`,
/// row 0 = ahead of the robot, column 0 = its left). Cells outside the grid are unknown.
pub fn observe(map: &TrinaryGrid, pose: &Pose2, cfg: &ObsConfig, out: &mut [f32]) {
    let n = cfg.size;
    let (c, s) = (pose.yaw.cos(), pose.yaw.sin());
    let meta = map.meta();
    let cell = |a: f64, b: f64| -> Cell {
        // a ahead, b to the left of the robot.
        let (x, y) = (pose.x + a * c - b * s, pose.y + a * s + b * c);
        match meta.world_to_cell(x, y) {
            Some((ix, iy)) => map.data()[meta.index(ix, iy)],
            None => Cell::Unknown,
        }
    };
    let half = n as f64 / 2.0;
    let (fine, rest) = out.split_at_mut(n * n);
    let (known, occ) = rest.split_at_mut(n * n);
    let fk = cfg.fine_samples;
    let ck = cfg.coarse_samples;
    for r in 0..n {
        for col in 0..n {
            let i = r * n + col;
            // Fine: any occupied sample → −1, else any free → +1.
            let (mut any_free, mut any_occ) = (false, false);
            for u in 0..fk {
                for v in 0..fk {
                    let a = (half - r as f64 - (u as f64 + 0.5) / fk as f64) * cfg.fine_m;
                    let b = (half - col as f64 - (v as f64 + 0.5) / fk as f64) * cfg.fine_m;
                    match cell(a, b) {
                        Cell::Occupied => any_occ = true,
                        Cell::Free => any_free = true,
                        Cell::Unknown => {}
                    }
                }
            }
            fine[i] = if any_occ {
                -1.0
            } else if any_free {
                1.0
            } else {
                0.0
            };
            let (mut nk, mut no) = (0u32, 0u32);
            for u in 0..ck {
                for v in 0..ck {
                    let a = (half - r as f64 - (u as f64 + 0.5) / ck as f64) * cfg.coarse_m;
                    let b = (half - col as f64 - (v as f64 + 0.5) / ck as f64) * cfg.coarse_m;
                    match cell(a, b) {
                        Cell::Occupied => {
                            nk += 1;
                            no += 1;
                        }
                        Cell::Free => nk += 1,
                        Cell::Unknown => {}
                    }
                }
            }
            let m = (ck * ck) as f32;
            known[i] = nk as f32 / m;
            occ[i] = no as f32 / m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ogm::GridMeta;

    #[test]
    fn the_crop_is_heading_up_with_the_left_side_on_the_left() {
        // 20 m × 20 m at 0.05 m: free everywhere, one occupied cell 1 m north of the centre.
        let meta = GridMeta::new(400, 400, 0.05, Pose2::default());
        let mut g = TrinaryGrid::new(meta, Cell::Free);
        let (ix, iy) = meta.world_to_cell(10.0, 11.0).unwrap();
        g.data_mut()[meta.index(ix, iy)] = Cell::Occupied;
        // A 0.15 m block 4 m east, outside the fine crop: wide enough for the coarse samples.
        let (bx, by) = meta.world_to_cell(14.0, 10.0).unwrap();
        for dx in 0..3 {
            for dy in 0..3 {
                g.data_mut()[meta.index(bx + dx, by + dy)] = Cell::Occupied;
            }
        }
        let cfg = ObsConfig::default();
        let mut out = vec![0.0; cfg.len()];
        let n = cfg.size;
        let find = |out: &[f32]| {
            let idx = out[..n * n].iter().position(|&v| v == -1.0).unwrap();
            (idx / n, idx % n)
        };
        // Facing north: the wall is 1 m straight ahead, 10 fine pixels up from the centre.
        observe(
            &g,
            &Pose2::new(10.0, 10.0, std::f64::consts::FRAC_PI_2),
            &cfg,
            &mut out,
        );
        let (r, c) = find(&out);
        assert!(
            (n / 2 - 11..n / 2 - 9).contains(&r) && (n / 2 - 1..=n / 2).contains(&c),
            "{r} {c}"
        );
        // Facing east: north is to the robot's left, so the wall is in the left half.
        observe(&g, &Pose2::new(10.0, 10.0, 0.0), &cfg, &mut out);
        let (r, c) = find(&out);
        assert!(
            (n / 2 - 1..=n / 2).contains(&r) && (n / 2 - 11..n / 2 - 9).contains(&c),
            "{r} {c}"
        );
        // Coarse channels: everything known; the block is 1–4 of the 25 samples of a pixel.
        assert!(out[n * n..2 * n * n].iter().all(|&v| v == 1.0));
        let occ: f32 = out[2 * n * n..].iter().sum();
        assert!((1.0 / 25.0..=4.0 / 25.0 + 1e-6).contains(&occ), "{occ}");
    }

    #[test]
    fn outside_the_grid_is_unknown() {
        let meta = GridMeta::new(20, 20, 0.05, Pose2::default());
        let g = TrinaryGrid::new(meta, Cell::Free);
        let cfg = ObsConfig::default();
        let mut out = vec![9.0; cfg.len()];
        observe(&g, &Pose2::new(0.5, 0.5, 0.3), &cfg, &mut out);
        let n = cfg.size;
        assert_eq!(
            out[0], 0.0,
            "far corner of the fine crop is off the 1 m grid"
        );
        assert_eq!(out[(n / 2) * n + n / 2], 1.0);
        let k = out[n * n..2 * n * n].iter().sum::<f32>();
        assert_eq!(
            k, 4.0,
            "the 1 m grid covers exactly 2 × 2 of the 0.5 m pixels"
        );
    }
}
