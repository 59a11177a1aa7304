//! Odometry noise (Thrun, Burgard, Fox, *Probabilistic Robotics*, `sample_motion_model_odometry`,
//! table 5.6): each relative motion is split into (δrot1, δtrans, δrot2) and perturbed with
//! zero-mean Gaussians of variance
//! `σ²_rot1 = α1·δrot1² + α2·δtrans²`, `σ²_trans = α3·δtrans² + α4·(δrot1² + δrot2²)`,
//! `σ²_rot2 = α1·δrot2² + α2·δtrans²`. Used to turn a log's *corrected* poses (Intel gfs) into a
//! drifting odometry the mapper must correct. Seeded: the same seed gives the same odometry.
//!
//! The `per_step` model is the corrected-log benchmark's (issue 28; [`OdometryNoise::benchmark`]):
//! each relative motion `(lx, ly, dθ)` in the previous pose's frame gets per-axis translation
//! noise `σ = 0.05·|step| + 0.002 m` and rotation noise `σ = 0.05·|dθ| + 0.02 rad/m·|step| +
//! 0.001 rad`; the first pose is exact.
use ogm::{Pose2, wrap_angle};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryNoise {
    /// Which model perturbs the steps: `alpha` (the α1..α4 odometry motion model) or
    /// `per_step` (the benchmark's per-axis model, its `step_*` keys).
    pub model: NoiseModel,
    /// rad²/rad² — rotation noise from rotation (0.0025 → 5 % std).
    pub alpha1: f64,
    /// rad²/m² — rotation noise from translation (0.0004 → 0.02 rad ≈ 1.15° per metre).
    pub alpha2: f64,
    /// m²/m² — translation noise from translation (0.0025 → 5 % std).
    pub alpha3: f64,
    /// m²/rad² — translation noise from rotation (0.0001 → 1 cm per radian).
    pub alpha4: f64,
    /// `per_step`: translation σ per axis as a fraction of the step length.
    pub step_translation_fraction: f64,
    /// `per_step`: translation σ floor (m).
    pub step_translation_floor: f64,
    /// `per_step`: rotation σ as a fraction of the step's turn.
    pub step_rotation_fraction: f64,
    /// `per_step`: rotation σ per metre of the step (rad/m).
    pub step_rotation_per_metre: f64,
    /// `per_step`: rotation σ floor (rad).
    pub step_rotation_floor: f64,
    pub seed: u64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseModel {
    #[default]
    Alpha,
    PerStep,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        OdometryNoise {
            model: NoiseModel::Alpha,
            alpha1: 0.0025,
            alpha2: 0.0004,
            alpha3: 0.0025,
            alpha4: 0.0001,
            step_translation_fraction: 0.05,
            step_translation_floor: 0.002,
            step_rotation_fraction: 0.05,
            step_rotation_per_metre: 0.02,
            step_rotation_floor: 0.001,
            seed: 7,
        }
    }
}

impl OdometryNoise {
    /// Replace each scan's odometry pose by the noisy one (what `map --add-odometry-noise` and
    /// the Intel benchmarks feed the mapper); returns the poses the scans carried before.
    pub fn perturb_scans(&self, scans: &mut [crate::LaserScan]) -> Vec<Pose2> {
        let truth: Vec<Pose2> = scans.iter().map(|s| s.odom).collect();
        for (s, o) in scans.iter_mut().zip(self.perturb(&truth)) {
            s.odom = o;
        }
        truth
    }

    /// The corrected-log benchmark's preset (issue 28): the `per_step` model with `seed`.
    pub fn benchmark(seed: u64) -> OdometryNoise {
        OdometryNoise {
            model: NoiseModel::PerStep,
            seed,
            ..OdometryNoise::default()
        }
    }

    /// Noisy odometry poses for a sequence of true poses; starts at the first true pose.
    pub fn perturb(&self, truth: &[Pose2]) -> Vec<Pose2> {
        match self.model {
            NoiseModel::Alpha => self.perturb_alpha(truth),
            NoiseModel::PerStep => self.perturb_per_step(truth),
        }
    }

    /// The `per_step` model: per-axis Gaussian noise on each step in the previous pose's frame.
    fn perturb_per_step(&self, truth: &[Pose2]) -> Vec<Pose2> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let mut out = Vec::with_capacity(truth.len());
        let Some(&first) = truth.first() else {
            return out;
        };
        out.push(first);
        let mut gauss = |sigma: f64| -> f64 {
            Normal::new(0.0, sigma.max(0.0))
                .map(|n| n.sample(&mut rng))
                .unwrap_or(0.0)
        };
        let mut prev = first;
        for w in truth.windows(2) {
            let d = w[0].inverse().compose(&w[1]);
            let step = d.x.hypot(d.y);
            let st = self.step_translation_fraction * step + self.step_translation_floor;
            let sr = self.step_rotation_fraction * d.yaw.abs()
                + self.step_rotation_per_metre * step
                + self.step_rotation_floor;
            let noisy = Pose2::new(d.x + gauss(st), d.y + gauss(st), d.yaw + gauss(sr));
            prev = prev.compose(&noisy);
            prev.yaw = wrap_angle(prev.yaw);
            out.push(prev);
        }
        out
    }

    fn perturb_alpha(&self, truth: &[Pose2]) -> Vec<Pose2> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let mut out = Vec::with_capacity(truth.len());
        let Some(&first) = truth.first() else {
            return out;
        };
        out.push(first);
        let mut gauss = |var: f64| -> f64 {
            Normal::new(0.0, var.max(0.0).sqrt())
                .map(|n| n.sample(&mut rng))
                .unwrap_or(0.0)
        };
        for w in truth.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            let trans = dx.hypot(dy);
            let rot1 = if trans < 1e-6 {
                0.0
            } else {
                wrap_angle(dy.atan2(dx) - a.yaw)
            };
            let rot2 = wrap_angle(b.yaw - a.yaw - rot1);
            let r1 = rot1 - gauss(self.alpha1 * rot1 * rot1 + self.alpha2 * trans * trans);
            let t = trans
                - gauss(self.alpha3 * trans * trans + self.alpha4 * (rot1 * rot1 + rot2 * rot2));
            let r2 = rot2 - gauss(self.alpha1 * rot2 * rot2 + self.alpha2 * trans * trans);
            let prev = *out.last().unwrap_or(&first);
            let yaw1 = prev.yaw + r1;
            out.push(Pose2::new(
                prev.x + t * yaw1.cos(),
                prev.y + t * yaw1.sin(),
                wrap_angle(yaw1 + r2),
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_noise_reproduces_and_noise_is_seeded() {
        let truth: Vec<Pose2> = (0..50)
            .map(|k| Pose2::new(k as f64 * 0.5, (k as f64 * 0.3).sin(), k as f64 * 0.05))
            .collect();
        let zero = OdometryNoise {
            alpha1: 0.0,
            alpha2: 0.0,
            alpha3: 0.0,
            alpha4: 0.0,
            seed: 1,
            ..OdometryNoise::default()
        };
        for (a, b) in zero.perturb(&truth).iter().zip(&truth) {
            assert!((a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9);
            assert!(wrap_angle(a.yaw - b.yaw).abs() < 1e-9);
        }
        let n = OdometryNoise::default();
        let (p, q) = (n.perturb(&truth), n.perturb(&truth));
        assert_eq!(p, q);
        let end = p.last().unwrap();
        let t = truth.last().unwrap();
        let drift = (end.x - t.x).hypot(end.y - t.y);
        assert!(drift > 0.05 && drift < 20.0, "drift {drift}");
        let other = OdometryNoise { seed: 8, ..n }.perturb(&truth);
        assert_ne!(other, p);
        // On scans: the odometry becomes the noisy sequence, the old poses come back.
        let mut scans: Vec<crate::LaserScan> = truth
            .iter()
            .map(|&odom| crate::LaserScan {
                ranges: vec![1.0],
                angle_min: 0.0,
                angle_increment: 0.0,
                range_max: 80.0,
                timestamp: 0.0,
                odom,
            })
            .collect();
        assert_eq!(n.perturb_scans(&mut scans), truth);
        assert_eq!(scans.iter().map(|s| s.odom).collect::<Vec<_>>(), p);
    }

    /// The per-step preset: its step errors have the stated spread (σ = 0.05·1 m + 0.002 per
    /// axis on 1 m steps; 0.05·0.5 + 0.02 + 0.001 rad on 0.5 rad turns), and the first pose is
    /// exact.
    #[test]
    fn per_step_preset_has_the_stated_spread() {
        // Each step: 1 m forward, then a 0.5 rad turn.
        let mut truth = vec![Pose2::default()];
        for _ in 0..4000 {
            let last = truth[truth.len() - 1];
            truth.push(last.compose(&Pose2::new(1.0, 0.0, 0.5)));
        }
        let noisy = OdometryNoise::benchmark(3).perturb(&truth);
        assert_eq!(noisy[0], truth[0]);
        let (mut sx, mut sy, mut sr) = (0.0, 0.0, 0.0);
        let n = (noisy.len() - 1) as f64;
        for w in noisy.windows(2) {
            let d = w[0].inverse().compose(&w[1]);
            sx += (d.x - 1.0).powi(2);
            sy += d.y.powi(2);
            sr += wrap_angle(d.yaw - 0.5).powi(2);
        }
        let (sx, sy, sr) = ((sx / n).sqrt(), (sy / n).sqrt(), (sr / n).sqrt());
        for (got, want) in [(sx, 0.052), (sy, 0.052), (sr, 0.046)] {
            assert!((got - want).abs() < 0.1 * want, "σ {got} vs {want}");
        }
        assert_ne!(noisy, OdometryNoise::benchmark(4).perturb(&truth));
    }
}
