//! Simulator configuration (JSON, unknown keys rejected) and its validation.
//!
//! Units are in the key names (`_m`, `_deg`, `_px`); angles are converted to radians on use.
//! Error-model magnitudes are [`Param`]s: a number (fixed) or `[lo, hi]` (drawn uniformly once
//! per episode, then scaled by the model's `severity`; the drawn values are recorded in
//! [`crate::ErrorParams`]).

use std::path::Path;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::clutter::ClutterConfig;

mod validate;

/// How the world is rasterized, sensed and collided with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Engine {
    /// Exact ray casting against the plan's wall segments (uniform-grid accelerated), exact
    /// disc-vs-segment collision, cells free when their centre lies inside the polygon.
    Exact,
    /// PseudoSLAM's pixel world: truncated vertex coordinates, lattice fill, 11/10 px obstacle
    /// border, beams sampled at integer pixel radii with rounding, the 361×30-sample disc patch
    /// for collision, lengths rounded to whole pixels. For parity with the original.
    Pseudoslam,
}

/// How a scan updates the observed map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapUpdate {
    /// Log-odds fusion (hit/miss increments, clamped), every cell updated at most once per scan.
    LogOdds,
    /// PseudoSLAM: each observed cell is overwritten with the latest scan's value.
    Overwrite,
}

/// Is `v` outside (0, max] (NaN included)?
fn out_of(v: f64, max: f64) -> bool {
    v.is_nan() || v <= 0.0 || v > max
}

/// Most furniture or clutter pieces of one kind per world.
const MAX_PIECES: usize = 1000;

/// A fixed value or a uniform range `[lo, hi]` drawn once per episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Param {
    Fixed(f64),
    Range([f64; 2]),
}

impl Default for Param {
    fn default() -> Self {
        Param::Fixed(0.0)
    }
}

impl Param {
    pub fn lo(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Range([a, _]) => a,
        }
    }
    pub fn hi(&self) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Range([_, b]) => b,
        }
    }
    /// Draw a value (a fixed value consumes no randomness, so adding a range elsewhere does
    /// not change what the other draws give).
    pub fn draw(&self, rng: &mut impl Rng) -> f64 {
        match *self {
            Param::Fixed(v) => v,
            Param::Range([a, b]) if a == b => a,
            Param::Range([a, b]) => rng.random_range(a..=b),
        }
    }
    pub fn is_zero(&self) -> bool {
        self.lo() == 0.0 && self.hi() == 0.0
    }
    fn check(&self, key: &str, min: f64, max: f64) -> Result<(), SimError> {
        let (a, b) = (self.lo(), self.hi());
        if !(a.is_finite() && b.is_finite()) || a > b || a < min || b > max {
            return Err(SimError::config(
                key,
                format!(
                    "expected a number or [lo, hi] with {min} <= lo <= hi <= {max}, got {self:?}"
                ),
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Free-form label, shown in reports.
    #[serde(default)]
    pub name: String,
    pub engine: Engine,
    /// Metres per cell of the ground truth and of every map.
    pub resolution_m: f64,
    /// Border around the plan's bounding box (exact engine; PseudoSLAM uses its fixed 11/10 px).
    #[serde(default = "default_margin")]
    pub margin_m: f64,
    /// Refuse plans whose grid would have more cells than this (memory guard).
    #[serde(default = "default_max_cells")]
    pub max_cells: u64,
    pub robot: RobotConfig,
    pub start: StartConfig,
    pub laser: LaserConfig,
    pub map: MapConfig,
    #[serde(default)]
    pub furniture: FurnitureConfig,
    #[serde(default)]
    pub errors: ErrorConfig,
}

fn default_margin() -> f64 {
    1.0
}
fn default_max_cells() -> u64 {
    50_000_000
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub radius_m: f64,
    /// Forward action length (PseudoSLAM `stepLength.linear`).
    pub step_m: f64,
    /// Turn action angle (PseudoSLAM `stepLength.angular`).
    pub turn_deg: f64,
    /// Motion is cut into sub-steps of at most this length / angle, each collision-checked and
    /// followed by a scan (PseudoSLAM: 7 px and 10°).
    pub substep_m: f64,
    pub substep_deg: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartConfig {
    /// Sample the start pose in free space at each reset (PseudoSLAM `resetRandomPose`).
    pub random: bool,
    /// Fixed start pose in plan coordinates (used when `random` is false and it is collision-free).
    #[serde(default)]
    pub x_m: f64,
    #[serde(default)]
    pub y_m: f64,
    #[serde(default)]
    pub yaw_deg: f64,
    /// Random starts keep at least this distance between the robot centre and any wall.
    #[serde(default)]
    pub clearance_m: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaserConfig {
    pub range_m: f64,
    pub fov_deg: f64,
    /// Angle between beams.
    pub resolution_deg: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapConfig {
    pub update: MapUpdate,
    #[serde(default = "d_p_hit")]
    pub p_hit: f64,
    #[serde(default = "d_p_miss")]
    pub p_miss: f64,
    #[serde(default = "d_p_min")]
    pub p_min: f64,
    #[serde(default = "d_p_max")]
    pub p_max: f64,
    /// Trinary export: observed cells with p > occupied_threshold are occupied, p < free_threshold
    /// free, the rest unknown.
    #[serde(default = "d_half")]
    pub occupied_threshold: f64,
    #[serde(default = "d_half")]
    pub free_threshold: f64,
}

fn d_p_hit() -> f64 {
    0.55
}
fn d_p_miss() -> f64 {
    0.49
}
fn d_p_min() -> f64 {
    0.1
}
fn d_p_max() -> f64 {
    0.9
}
fn d_half() -> f64 {
    0.5
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FurnitureConfig {
    /// Number of random obstacles (rectangles and round tables) placed in free space per world.
    pub count: usize,
    #[serde(default)]
    pub min_size_m: f64,
    #[serde(default)]
    pub max_size_m: f64,
    /// Minimum gap between an obstacle and any wall or other obstacle.
    #[serde(default)]
    pub clearance_m: f64,
    /// Chairs, tables and shelves as a 2-D laser sees them ([`crate::clutter`]).
    #[serde(default, skip_serializing_if = "ClutterConfig::is_off")]
    pub clutter: ClutterConfig,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ErrorConfig {
    #[serde(default)]
    pub sensor_noise: SensorNoiseConfig,
    #[serde(default)]
    pub odometry: OdometryConfig,
    #[serde(default)]
    pub heading: HeadingConfig,
    #[serde(default)]
    pub glass: GlassConfig,
    /// People walking through the survey (accidental observations that move).
    #[serde(default, skip_serializing_if = "PeopleConfig::is_off")]
    pub people: PeopleConfig,
    #[serde(default)]
    pub pseudoslam: PseudoslamErrorConfig,
}

/// People walking back and forth on straight free lines ([`crate::people`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeopleConfig {
    #[serde(default)]
    pub severity: f64,
    /// Walkers per episode (severity × draw, rounded).
    #[serde(default)]
    pub count: Param,
    /// Walking speed (m/s); one robot action takes [`crate::people::ACTION_S`] seconds.
    #[serde(default)]
    pub speed_mps: Param,
    /// Radius of a walker's legs and body as the laser sees it (m).
    #[serde(default = "d_person_radius")]
    pub radius_m: f64,
}

impl PeopleConfig {
    pub fn is_off(&self) -> bool {
        self.severity == 0.0 && self.count == Param::default()
    }
}

impl Default for PeopleConfig {
    fn default() -> Self {
        PeopleConfig {
            severity: 0.0,
            count: Param::default(),
            speed_mps: Param::default(),
            radius_m: d_person_radius(),
        }
    }
}

fn d_person_radius() -> f64 {
    0.2
}

/// Range-finder noise (exact engine).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoiseConfig {
    #[serde(default)]
    pub severity: f64,
    /// Gaussian range noise std (m).
    #[serde(default)]
    pub range_sigma_m: Param,
    /// Probability per beam of a spurious short return (dust, hair, mixed pixels at edges).
    #[serde(default)]
    pub spurious_prob: Param,
    /// Probability per beam of no return (dark/specular surface): the beam is dropped.
    #[serde(default)]
    pub dropout_prob: Param,
}

/// Odometry drift of the pose the map is built with.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdometryConfig {
    #[serde(default)]
    pub severity: f64,
    /// Systematic scale error of travelled distance (wheel radius mis-calibration), e.g. 0.02.
    #[serde(default)]
    pub scale_error: Param,
    /// Random translation error, std in m per √m travelled (wheel slip).
    #[serde(default)]
    pub trans_sigma_per_sqrt_m: Param,
    /// Random rotation error, std in degrees per √rad turned.
    #[serde(default)]
    pub rot_sigma_deg_per_sqrt_rad: Param,
    /// Random rotation error from translation, std in degrees per √m travelled.
    #[serde(default)]
    pub rot_sigma_deg_per_sqrt_m: Param,
}

/// Heading errors: gyro/wheel-base bias and scan-matching failures.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingConfig {
    #[serde(default)]
    pub severity: f64,
    /// Systematic heading drift in degrees per metre travelled (signed).
    #[serde(default)]
    pub drift_deg_per_m: Param,
    /// Probability per action of a sudden rotation jump.
    #[serde(default)]
    pub jump_prob: Param,
    /// Jump magnitude in degrees, drawn per jump in [lo, hi] with a random sign.
    #[serde(default)]
    pub jump_deg: Param,
}

/// Glass walls: beams pass through some wall segments (exact engine).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlassConfig {
    #[serde(default)]
    pub severity: f64,
    /// Fraction of wall segments at least `min_length_m` long that are glass.
    #[serde(default)]
    pub wall_fraction: Param,
    #[serde(default = "d_glass_len")]
    pub min_length_m: f64,
    /// Probability that a beam hitting glass within `max_incidence_deg` of the normal passes.
    #[serde(default)]
    pub pass_prob: Param,
    #[serde(default = "d_glass_inc")]
    pub max_incidence_deg: f64,
    /// Open doors per episode (severity × draw, rounded): openings of `door_width_m` in wall
    /// segments that every beam passes ([`crate::doors`]).
    #[serde(default, skip_serializing_if = "Param::is_zero")]
    pub doors: Param,
    #[serde(default = "d_door_width", skip_serializing_if = "is_default_door")]
    pub door_width_m: f64,
}

impl Default for GlassConfig {
    /// Glass off; the field defaults of a config without `glass` (zeros, as before doors).
    fn default() -> Self {
        GlassConfig {
            severity: 0.0,
            wall_fraction: Param::default(),
            min_length_m: 0.0,
            pass_prob: Param::default(),
            max_incidence_deg: 0.0,
            doors: Param::default(),
            door_width_m: d_door_width(),
        }
    }
}

fn d_door_width() -> f64 {
    0.9
}
fn is_default_door(w: &f64) -> bool {
    *w == d_door_width()
}

fn d_glass_len() -> f64 {
    1.0
}
fn d_glass_inc() -> f64 {
    60.0
}

/// PseudoSLAM's own noise, for parity: a diagonal integer beam offset and a per-scan rigid
/// registration error (std = 0.1·value, as the original scales its config).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PseudoslamErrorConfig {
    #[serde(default)]
    pub severity: f64,
    /// `laser.noiseSigma`: std (px) of the per-beam offset added to both row and column.
    #[serde(default)]
    pub noise_sigma_px: Param,
    /// `slamError.linear` (px); the applied std is 0.1 × this.
    #[serde(default)]
    pub registration_linear_px: Param,
    /// `slamError.angular` (deg); the applied std is 0.1 × this.
    #[serde(default)]
    pub registration_angular_deg: Param,
}

impl SimConfig {
    /// Parse and validate a JSON config.
    pub fn from_json(text: &str, source: &str) -> Result<Self, SimError> {
        let cfg: SimConfig = serde_json::from_str(text).map_err(|e| SimError::Parse {
            source_name: source.to_string(),
            line: e.line(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|e| match e {
            SimError::Config { key, message } => SimError::ConfigIn {
                source_name: source.to_string(),
                key,
                message,
            },
            other => other,
        })?;
        Ok(cfg)
    }

    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_json(&text, &path.display().to_string())
    }

    /// Pixels per metre of the PseudoSLAM engine (`meter2pixel`), an integer.
    pub fn meter2pixel(&self) -> f64 {
        (1.0 / self.resolution_m).round()
    }

    /// Set every error model's severity to zero (the error-free configuration).
    pub fn without_errors(&self) -> SimConfig {
        let mut c = self.clone();
        c.errors.sensor_noise.severity = 0.0;
        c.errors.odometry.severity = 0.0;
        c.errors.heading.severity = 0.0;
        c.errors.glass.severity = 0.0;
        c.errors.people.severity = 0.0;
        c.errors.pseudoslam.severity = 0.0;
        c
    }
}
