//! The five SLAM error models: the parameters drawn for one episode, and how each perturbs
//! beams and poses. What each imitates is documented on its fields and in the README.

use ogm::Pose2;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::config::ErrorConfig;

/// Error parameters drawn for one episode (severity already applied). Recorded in errors.json.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorParams {
    /// Sensor noise: Gaussian range noise std (m) — range-finder timing/phase noise.
    pub range_sigma_m: f64,
    /// Sensor noise: probability per beam of a spurious short return — dust, hair, mixed pixels.
    pub spurious_prob: f64,
    /// Sensor noise: probability per beam of no return — dark or specular surfaces, glancing
    /// angles; the beam is missing from the scan (a hole in the observation).
    pub dropout_prob: f64,
    /// Linear offsets: odometry distance scale error — wheel radius mis-calibration.
    pub odom_scale_error: f64,
    /// Linear offsets: translation random walk (m/√m) — wheel slip.
    pub odom_trans_sigma: f64,
    /// Angular offsets: rotation random walk per √rad turned (rad/√rad) — slip while turning.
    pub odom_rot_sigma_per_rad: f64,
    /// Angular offsets: rotation random walk per √m travelled (rad/√m) — uneven wheel slip.
    pub odom_rot_sigma_per_m: f64,
    /// Angular offsets: systematic heading drift (rad per m) — gyro bias / wheel-base error.
    pub heading_drift_per_m: f64,
    /// Angular offsets: probability per action of a sudden rotation jump — a scan-matching failure.
    pub jump_prob: f64,
    /// Jump magnitude range (rad), sign random.
    pub jump_min: f64,
    pub jump_max: f64,
    /// Accidental observations: fraction of long wall segments that are glass.
    pub glass_fraction: f64,
    /// Probability a beam meeting glass near normal incidence passes through.
    pub glass_pass_prob: f64,
    /// cos of the largest incidence angle (from the normal) at which glass transmits.
    pub glass_cos_incidence: f64,
    pub glass_min_length_m: f64,
    /// Accidental observations: open doors this episode, and their width (m).
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub open_doors: usize,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub door_width_m: f64,
    /// Accidental observations: people walking through the survey, their speed (m/s) and
    /// radius (m).
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub people: usize,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub people_speed_mps: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub people_radius_m: f64,
    /// PseudoSLAM parity: per-beam diagonal offset std (cells).
    pub pseudo_beam_sigma_px: f64,
    /// PseudoSLAM parity: per-scan registration error std, translation (cells) and rotation (rad).
    pub pseudo_reg_linear_px: f64,
    pub pseudo_reg_angular: f64,
}

impl ErrorParams {
    /// Draw one episode's parameters. Each model's `severity` scales its magnitudes
    /// (probabilities are clamped to 1); severity 0 switches a model off.
    pub fn draw(cfg: &ErrorConfig, rng: &mut impl Rng) -> ErrorParams {
        let sn = &cfg.sensor_noise;
        let od = &cfg.odometry;
        let hd = &cfg.heading;
        let gl = &cfg.glass;
        let ps = &cfg.pseudoslam;
        let deg = std::f64::consts::PI / 180.0;
        let mut p = ErrorParams {
            range_sigma_m: sn.severity * sn.range_sigma_m.draw(rng),
            spurious_prob: (sn.severity * sn.spurious_prob.draw(rng)).min(1.0),
            dropout_prob: (sn.severity * sn.dropout_prob.draw(rng)).min(1.0),
            odom_scale_error: od.severity * od.scale_error.draw(rng),
            odom_trans_sigma: od.severity * od.trans_sigma_per_sqrt_m.draw(rng),
            odom_rot_sigma_per_rad: od.severity * od.rot_sigma_deg_per_sqrt_rad.draw(rng) * deg,
            odom_rot_sigma_per_m: od.severity * od.rot_sigma_deg_per_sqrt_m.draw(rng) * deg,
            heading_drift_per_m: hd.severity * hd.drift_deg_per_m.draw(rng) * deg,
            jump_prob: (hd.severity * hd.jump_prob.draw(rng)).min(1.0),
            jump_min: hd.severity * hd.jump_deg.lo() * deg,
            jump_max: hd.severity * hd.jump_deg.hi() * deg,
            glass_fraction: (gl.severity * gl.wall_fraction.draw(rng)).min(1.0),
            glass_pass_prob: if gl.severity > 0.0 {
                gl.pass_prob.draw(rng).min(1.0)
            } else {
                0.0
            },
            glass_cos_incidence: (gl.max_incidence_deg * deg).cos(),
            glass_min_length_m: gl.min_length_m,
            pseudo_beam_sigma_px: ps.severity * ps.noise_sigma_px.draw(rng),
            pseudo_reg_linear_px: 0.1 * ps.severity * ps.registration_linear_px.draw(rng),
            pseudo_reg_angular: 0.1 * ps.severity * ps.registration_angular_deg.draw(rng) * deg,
            ..ErrorParams::default()
        };
        // Drawn last and only when on, so configs without them draw exactly as before.
        if gl.severity > 0.0 && !gl.doors.is_zero() {
            p.open_doors = episode_count(gl.severity * gl.doors.draw(rng));
            p.door_width_m = gl.door_width_m;
        }
        let pe = &cfg.people;
        if pe.severity > 0.0 && !pe.count.is_zero() {
            p.people = episode_count(pe.severity * pe.count.draw(rng));
            p.people_speed_mps = pe.speed_mps.draw(rng);
            p.people_radius_m = pe.radius_m;
        }
        p
    }

    /// True when no model can perturb anything: the erroneous map is then the error-free map.
    pub fn is_error_free(&self) -> bool {
        self.range_sigma_m == 0.0
            && self.spurious_prob == 0.0
            && self.dropout_prob == 0.0
            && !self.has_odometry_error()
            && self.jump_prob == 0.0
            && (self.glass_fraction == 0.0 || self.glass_pass_prob == 0.0)
            && self.open_doors == 0
            && self.people == 0
            && self.pseudo_beam_sigma_px == 0.0
            && self.pseudo_reg_linear_px == 0.0
            && self.pseudo_reg_angular == 0.0
    }

    pub fn has_odometry_error(&self) -> bool {
        self.odom_scale_error != 0.0
            || self.odom_trans_sigma != 0.0
            || self.odom_rot_sigma_per_rad != 0.0
            || self.odom_rot_sigma_per_m != 0.0
            || self.heading_drift_per_m != 0.0
    }

    pub fn has_sensor_noise(&self) -> bool {
        self.range_sigma_m != 0.0 || self.spurious_prob != 0.0 || self.dropout_prob != 0.0
    }

    /// The odometry reading of a true relative motion `delta` (robot frame): scale error and
    /// heading drift proportional to the motion, plus random walks whose variance grows linearly
    /// with distance / angle (so the result does not depend on how the motion is cut up).
    pub fn odometry(&self, delta: &Pose2, rng: &mut impl Rng) -> Pose2 {
        if !self.has_odometry_error() {
            return *delta;
        }
        let d = delta.x.hypot(delta.y);
        let turn = delta.yaw.abs();
        let mut n = |s: f64| if s > 0.0 { normal(rng) * s } else { 0.0 };
        let scale = 1.0
            + self.odom_scale_error
            + if d > 0.0 {
                n(self.odom_trans_sigma / d.sqrt())
            } else {
                0.0
            };
        let dyaw = self.heading_drift_per_m * d
            + n(self.odom_rot_sigma_per_rad * turn.sqrt())
            + n(self.odom_rot_sigma_per_m * d.sqrt());
        Pose2::new(delta.x * scale, delta.y * scale, delta.yaw + dyaw)
    }

    /// Measured beam from the true range `r` (hit or max range): noise, spurious return, or
    /// `None` for a dropout (no return: the beam is missing from the scan, as a mapper that
    /// ignores invalid ranges sees it).
    pub fn measure(
        &self,
        r: f64,
        hit: bool,
        max_range: f64,
        rng: &mut impl Rng,
    ) -> Option<(f64, bool)> {
        if !self.has_sensor_noise() {
            return Some((r, hit));
        }
        if self.dropout_prob > 0.0 && hit && rng.random_bool(self.dropout_prob) {
            return None;
        }
        if self.spurious_prob > 0.0 && rng.random_bool(self.spurious_prob) {
            return Some((rng.random_range(0.0..=r.max(1e-6)), true));
        }
        if hit && self.range_sigma_m > 0.0 {
            let noisy = (r + normal(rng) * self.range_sigma_m).clamp(0.0, max_range);
            return Some((noisy, noisy < max_range));
        }
        Some((r, hit))
    }
}

/// Most open doors or people in one episode, whatever the severity.
pub const MAX_EPISODE_COUNT: f64 = 100.0;

/// A drawn count × severity, rounded and capped at [`MAX_EPISODE_COUNT`] (NaN: none).
fn episode_count(v: f64) -> usize {
    v.round().clamp(0.0, MAX_EPISODE_COUNT) as usize
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}
fn is_zero_count(v: &usize) -> bool {
    *v == 0
}

/// A standard normal draw.
pub fn normal(rng: &mut impl Rng) -> f64 {
    // Normal::new(0, 1) cannot fail; fall back to 0 rather than panic.
    Normal::new(0.0, 1.0).map(|n| n.sample(rng)).unwrap_or(0.0)
}

/// One discrete event of an episode, recorded in errors.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorEvent {
    /// Action index (0-based) at which it happened.
    pub step: usize,
    pub kind: String,
    /// Jump angle (rad).
    pub value: f64,
}
