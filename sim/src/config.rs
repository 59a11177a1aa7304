//! Simulator configuration (JSON, unknown keys rejected) and its validation.
//!
//! Units are in the key names (`_m`, `_deg`, `_px`); angles are converted to radians on use.
//! Error-model magnitudes are [`Param`]s: a number (fixed) or `[lo, hi]` (drawn uniformly once
//! per episode, then scaled by the model's `severity`; the drawn values are recorded in
//! [`crate::ErrorParams`]).

use std::path::Path;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::clutter::ClutterConfig;

use crate::SimError;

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

    /// Check every value; errors name the key.
    pub fn validate(&self) -> Result<(), SimError> {
        let pos = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::config(
                    key,
                    format!("expected a positive number, got {v}"),
                ))
            }
        };
        let nonneg = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SimError::config(
                    key,
                    format!("expected a number >= 0, got {v}"),
                ))
            }
        };
        pos("resolution_m", self.resolution_m)?;
        // Bounds of docs/reliability.md: every loop and grid sized by the config stays finite.
        let within = |key: &str, v: f64, lo: f64, hi: f64| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(SimError::config(
                    key,
                    format!("expected {lo} to {hi}, got {v}"),
                ))
            }
        };
        within("resolution_m", self.resolution_m, 1e-4, 1.0)?;
        within("robot.substep_m", self.robot.substep_m, 1e-4, 10.0)?;
        within("robot.substep_deg", self.robot.substep_deg, 1e-3, 360.0)?;
        within("robot.step_m", self.robot.step_m, 0.0, 100.0)?;
        within("robot.radius_m", self.robot.radius_m, 0.0, 100.0)?;
        if self.robot.step_m / self.robot.substep_m > 1e5
            || self.robot.turn_deg / self.robot.substep_deg > 1e5
        {
            return Err(SimError::config(
                "robot.substep_m/substep_deg",
                format!(
                    "more than 100000 sub-steps per action (step {} m / {} m, turn {}° / {}°)",
                    self.robot.step_m,
                    self.robot.substep_m,
                    self.robot.turn_deg,
                    self.robot.substep_deg
                ),
            ));
        }
        if self.max_cells > ogm::MAX_CELLS as u64 {
            return Err(SimError::config(
                "max_cells",
                format!(
                    "expected at most 2^28 = {}, got {}",
                    ogm::MAX_CELLS,
                    self.max_cells
                ),
            ));
        }
        if self.engine == Engine::Pseudoslam {
            let m2p = 1.0 / self.resolution_m;
            if (m2p - m2p.round()).abs() > 1e-6 {
                return Err(SimError::config(
                    "resolution_m",
                    format!(
                        "engine pseudoslam needs a whole number of pixels per metre (1/resolution), got {m2p}"
                    ),
                ));
            }
        }
        nonneg("margin_m", self.margin_m)?;
        if self.max_cells == 0 {
            return Err(SimError::config(
                "max_cells",
                "expected a positive cell count".into(),
            ));
        }
        pos("robot.radius_m", self.robot.radius_m)?;
        nonneg("robot.step_m", self.robot.step_m)?;
        nonneg("robot.turn_deg", self.robot.turn_deg)?;
        if self.robot.turn_deg > 360.0 {
            return Err(SimError::config(
                "robot.turn_deg",
                format!("expected at most 360, got {}", self.robot.turn_deg),
            ));
        }
        pos("robot.substep_m", self.robot.substep_m)?;
        pos("robot.substep_deg", self.robot.substep_deg)?;
        nonneg("start.clearance_m", self.start.clearance_m)?;
        for (k, v) in [
            ("start.x_m", self.start.x_m),
            ("start.y_m", self.start.y_m),
            ("start.yaw_deg", self.start.yaw_deg),
        ] {
            if !v.is_finite() {
                return Err(SimError::config(
                    k,
                    format!("expected a finite number, got {v}"),
                ));
            }
        }
        pos("laser.range_m", self.laser.range_m)?;
        pos("laser.fov_deg", self.laser.fov_deg)?;
        if self.laser.fov_deg > 360.0 {
            return Err(SimError::config(
                "laser.fov_deg",
                format!(
                    "expected a field of view of at most 360 degrees, got {}",
                    self.laser.fov_deg
                ),
            ));
        }
        pos("laser.resolution_deg", self.laser.resolution_deg)?;
        if self.laser.fov_deg / self.laser.resolution_deg > 100_000.0 {
            return Err(SimError::config(
                "laser.resolution_deg",
                "more than 100000 beams per scan".into(),
            ));
        }
        if self.laser.range_m / self.resolution_m > 100_000.0 {
            return Err(SimError::config(
                "laser.range_m",
                "range exceeds 100000 cells".into(),
            ));
        }
        let m = &self.map;
        for (k, v) in [
            ("map.p_hit", m.p_hit),
            ("map.p_miss", m.p_miss),
            ("map.p_min", m.p_min),
            ("map.p_max", m.p_max),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(SimError::config(
                    k,
                    format!("expected a probability in (0, 1), got {v}"),
                ));
            }
        }
        if m.p_hit <= 0.5 {
            return Err(SimError::config(
                "map.p_hit",
                format!("expected > 0.5 (a hit raises occupancy), got {}", m.p_hit),
            ));
        }
        if m.p_miss >= 0.5 {
            return Err(SimError::config(
                "map.p_miss",
                format!("expected < 0.5 (a miss lowers occupancy), got {}", m.p_miss),
            ));
        }
        if !(m.p_min < 0.5 && m.p_max > 0.5) {
            return Err(SimError::config(
                "map.p_min",
                "expected p_min < 0.5 < p_max".into(),
            ));
        }
        if !(m.free_threshold > 0.0
            && m.free_threshold <= m.occupied_threshold
            && m.occupied_threshold < 1.0)
        {
            return Err(SimError::config(
                "map.free_threshold",
                format!(
                    "expected 0 < free_threshold <= occupied_threshold < 1, got {} / {}",
                    m.free_threshold, m.occupied_threshold
                ),
            ));
        }
        let f = &self.furniture;
        if f.count > 0 {
            pos("furniture.min_size_m", f.min_size_m)?;
            if f.max_size_m < f.min_size_m || !f.max_size_m.is_finite() {
                return Err(SimError::config(
                    "furniture.max_size_m",
                    format!("expected >= min_size_m, got {}", f.max_size_m),
                ));
            }
        }
        nonneg("furniture.clearance_m", f.clearance_m)?;
        // Each piece takes up to 200 placement tries: the counts bound the world's build time.
        for (key, n) in [
            ("furniture.count", f.count),
            ("furniture.clutter.chairs", f.clutter.chairs),
            ("furniture.clutter.tables", f.clutter.tables),
            ("furniture.clutter.shelves", f.clutter.shelves),
        ] {
            if n > MAX_PIECES {
                return Err(SimError::config(
                    key,
                    format!("expected at most {MAX_PIECES} pieces per world, got {n}"),
                ));
            }
        }
        let e = &self.errors;
        nonneg("errors.sensor_noise.severity", e.sensor_noise.severity)?;
        e.sensor_noise
            .range_sigma_m
            .check("errors.sensor_noise.range_sigma_m", 0.0, 10.0)?;
        e.sensor_noise
            .spurious_prob
            .check("errors.sensor_noise.spurious_prob", 0.0, 1.0)?;
        e.sensor_noise
            .dropout_prob
            .check("errors.sensor_noise.dropout_prob", 0.0, 1.0)?;
        nonneg("errors.odometry.severity", e.odometry.severity)?;
        e.odometry
            .scale_error
            .check("errors.odometry.scale_error", -0.5, 0.5)?;
        e.odometry.trans_sigma_per_sqrt_m.check(
            "errors.odometry.trans_sigma_per_sqrt_m",
            0.0,
            1.0,
        )?;
        e.odometry.rot_sigma_deg_per_sqrt_rad.check(
            "errors.odometry.rot_sigma_deg_per_sqrt_rad",
            0.0,
            90.0,
        )?;
        e.odometry.rot_sigma_deg_per_sqrt_m.check(
            "errors.odometry.rot_sigma_deg_per_sqrt_m",
            0.0,
            90.0,
        )?;
        nonneg("errors.heading.severity", e.heading.severity)?;
        e.heading
            .drift_deg_per_m
            .check("errors.heading.drift_deg_per_m", -90.0, 90.0)?;
        e.heading
            .jump_prob
            .check("errors.heading.jump_prob", 0.0, 1.0)?;
        e.heading
            .jump_deg
            .check("errors.heading.jump_deg", 0.0, 180.0)?;
        nonneg("errors.glass.severity", e.glass.severity)?;
        e.glass
            .wall_fraction
            .check("errors.glass.wall_fraction", 0.0, 1.0)?;
        e.glass
            .pass_prob
            .check("errors.glass.pass_prob", 0.0, 1.0)?;
        nonneg("errors.glass.min_length_m", e.glass.min_length_m)?;
        if !(0.0..=90.0).contains(&e.glass.max_incidence_deg) {
            return Err(SimError::config(
                "errors.glass.max_incidence_deg",
                format!("expected 0..=90, got {}", e.glass.max_incidence_deg),
            ));
        }
        e.glass.doors.check("errors.glass.doors", 0.0, 100.0)?;
        if !e.glass.doors.is_zero() && out_of(e.glass.door_width_m, 5.0) {
            return Err(SimError::config(
                "errors.glass.door_width_m",
                format!("expected 0 < width <= 5 m, got {}", e.glass.door_width_m),
            ));
        }
        nonneg("errors.people.severity", e.people.severity)?;
        e.people.count.check("errors.people.count", 0.0, 100.0)?;
        e.people
            .speed_mps
            .check("errors.people.speed_mps", 0.0, 5.0)?;
        if !e.people.count.is_zero() && out_of(e.people.radius_m, 1.0) {
            return Err(SimError::config(
                "errors.people.radius_m",
                format!("expected 0 < radius <= 1 m, got {}", e.people.radius_m),
            ));
        }
        nonneg("errors.pseudoslam.severity", e.pseudoslam.severity)?;
        e.pseudoslam
            .noise_sigma_px
            .check("errors.pseudoslam.noise_sigma_px", 0.0, 100.0)?;
        e.pseudoslam.registration_linear_px.check(
            "errors.pseudoslam.registration_linear_px",
            0.0,
            1000.0,
        )?;
        e.pseudoslam.registration_angular_deg.check(
            "errors.pseudoslam.registration_angular_deg",
            0.0,
            360.0,
        )?;
        if self.engine == Engine::Pseudoslam {
            if e.sensor_noise.severity > 0.0
                && e.sensor_noise.range_sigma_m.hi()
                    + e.sensor_noise.spurious_prob.hi()
                    + e.sensor_noise.dropout_prob.hi()
                    > 0.0
            {
                return Err(SimError::config("errors.sensor_noise", "range noise needs engine \"exact\" (PseudoSLAM has only its beam offset: errors.pseudoslam)".into()));
            }
            if e.glass.severity > 0.0 && e.glass.wall_fraction.hi() > 0.0 {
                return Err(SimError::config(
                    "errors.glass",
                    "glass walls need engine \"exact\" (the pixel world has no wall segments)"
                        .into(),
                ));
            }
            if e.people.severity > 0.0 && e.people.count.hi() > 0.0
                || e.glass.severity > 0.0 && e.glass.doors.hi() > 0.0
                || !self.furniture.clutter.is_off()
            {
                return Err(SimError::config(
                    "errors",
                    "people, open doors and clutter need engine \"exact\"".into(),
                ));
            }
        }
        Ok(())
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
