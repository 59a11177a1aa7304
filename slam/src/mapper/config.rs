//! Every knob of the 2-D mapper, read from JSON (missing keys keep their defaults).
use std::path::Path;

use ogm::{LogOddsParams, Pose2, Thresholds};
use serde::{Deserialize, Serialize};

use super::MotionFilter;
use crate::bnb::BnbParams;
use crate::bundle::GlobalRefinement;
use crate::matcher::{CorrelativeParams, RefineParams};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoopClosure {
    pub enabled: bool,
    pub min_score: f64,
    /// Only node–submap pairs closer than this (metres, current global estimate) are searched.
    pub max_constraint_distance: f64,
    /// Fraction of eligible node–submap pairs searched (seeded).
    pub sampling_ratio: f64,
    pub search: BnbParams,
    pub refine: RefineParams,
    pub translation_weight: f64,
    pub rotation_weight: f64,
    pub huber_scale: f64,
    /// The search window reaches only as far as the pose can have drifted since the robot was
    /// in the submap: `reach_floor + reach_per_metre·(distance travelled in between)` metres,
    /// capped by `search.linear_search_window`. 0 and 0: the configured window always.
    pub reach_floor: f64,
    pub reach_per_metre: f64,
    /// After each optimisation a loop closure still off by more than this (metres, or
    /// `max_residual_rotation` radians) disagrees with the rest of the graph and is dropped.
    /// 0 disables the check.
    pub max_residual_translation: f64,
    pub max_residual_rotation: f64,
}

impl Default for LoopClosure {
    fn default() -> Self {
        LoopClosure {
            enabled: true,
            min_score: 0.55,
            max_constraint_distance: 15.0,
            sampling_ratio: 0.3,
            search: BnbParams::default(),
            refine: RefineParams {
                occupied_space_weight: 20.0,
                translation_weight: 10.0,
                rotation_weight: 1.0,
                max_iterations: 10,
            },
            translation_weight: 1.1e4,
            rotation_weight: 1e5,
            huber_scale: 10.0,
            reach_floor: 1.0,
            reach_per_metre: 0.1,
            max_residual_translation: 1.0,
            max_residual_rotation: 0.2,
        }
    }
}

/// Every knob of the mapper; defaults are Cartographer 2-D's where it has one (see the README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapperConfig {
    pub resolution: f64,
    pub min_range: f64,
    /// Returns beyond this are treated as "no return".
    pub max_range: f64,
    /// No-return beams clear free space up to this length (Cartographer's
    /// `missing_data_ray_length`); 0 disables.
    pub max_free_ray: f64,
    /// Voxel size of the points used for matching (the grid gets every return).
    pub voxel_filter_size: f64,
    pub hit_probability: f64,
    pub miss_probability: f64,
    pub min_probability: f64,
    pub max_probability: f64,
    /// Miss probability of the final rendered map only (submaps keep `miss_probability`):
    /// with Cartographer's 0.49 a cell needs 36 misses to export as free, which sparse logs
    /// never reach; 0.4 (RTAB-Map, Hector) needs 4.
    pub render_miss_probability: f64,
    pub motion_filter: MotionFilter,
    /// Scans per submap before the next one starts (each submap ends with twice this many).
    pub num_range_data: usize,
    pub use_correlative_matching: bool,
    pub correlative: CorrelativeParams,
    /// A correlative match scoring below this (mean probability of the hits) is searched
    /// again with the wide window: on in-place turns the odometry heading can be off by more
    /// than the normal window, and the true pose then lies outside it. 0 disables.
    pub rescue_min_score: f64,
    /// The wide window of that second search.
    pub rescue: CorrelativeParams,
    /// Score ratio a weak match must reach: the wide result over the normal one to replace it,
    /// and the normal one over the odometry guess to move away from the guess.
    pub rescue_min_gain: f64,
    pub refine: RefineParams,
    /// The mapper's belief about the odometry: σ of each step between nodes. It sizes the
    /// local search window and weighs the odometry against the match.
    pub odometry_uncertainty: OdometryUncertainty,
    /// Information (1/m², 1/rad²) of a local match per unit of the refinement's scan Hessian:
    /// how far a match is trusted against the odometry, direction by direction. 0: the match
    /// alone (no fusion).
    pub match_information_scale: f64,
    /// The local search window grows to this many odometry σ of the step (large gaps between
    /// scans), up to 1 m and 0.6 rad.
    pub search_window_sigmas: f64,
    /// Local-SLAM pose-graph edges keep at least this fraction of their weight along the
    /// direction a node's match pins least (1: isotropic, the match information ignored).
    pub min_local_information_ratio: f64,
    pub loop_closure: LoopClosure,
    pub optimize_every_n_nodes: usize,
    /// Skip the periodic optimisation when no loop closure was added since the last one.
    pub optimize_only_after_new_loops: bool,
    pub intra_translation_weight: f64,
    pub intra_rotation_weight: f64,
    pub local_translation_weight: f64,
    pub local_rotation_weight: f64,
    pub optimization_iterations: usize,
    pub final_optimization_iterations: usize,
    /// Scan-to-map re-matching of every scan after the final optimisation (off by default).
    pub global_refinement: GlobalRefinement,
    /// Trinary export thresholds.
    pub occupied_threshold: f64,
    pub free_threshold: f64,
    pub seed: u64,
    /// Noise model used to fake odometry from corrected poses (`ganslam map --add-odometry-noise`).
    pub odometry_noise: crate::OdometryNoise,
    /// Free text, ignored.
    pub comment: String,
}

impl Default for MapperConfig {
    fn default() -> Self {
        MapperConfig {
            resolution: 0.05,
            min_range: 0.0,
            max_range: 30.0,
            max_free_ray: 5.0,
            voxel_filter_size: 0.025,
            hit_probability: 0.55,
            miss_probability: 0.49,
            min_probability: 0.1,
            max_probability: 0.9,
            render_miss_probability: 0.4,
            motion_filter: MotionFilter::default(),
            num_range_data: 90,
            use_correlative_matching: true,
            correlative: CorrelativeParams::default(),
            rescue_min_score: 0.0,
            rescue: CorrelativeParams {
                linear_search_window: 0.3,
                angular_search_window: 60f64.to_radians(),
                ..CorrelativeParams::default()
            },
            rescue_min_gain: 1.1,
            refine: RefineParams::default(),
            odometry_uncertainty: OdometryUncertainty::default(),
            match_information_scale: 20.0,
            search_window_sigmas: 3.0,
            min_local_information_ratio: 0.1,
            loop_closure: LoopClosure::default(),
            optimize_every_n_nodes: 90,
            optimize_only_after_new_loops: true,
            intra_translation_weight: 5e2,
            intra_rotation_weight: 1.6e3,
            local_translation_weight: 1e5,
            local_rotation_weight: 1e5,
            optimization_iterations: 10,
            final_optimization_iterations: 50,
            global_refinement: GlobalRefinement::default(),
            occupied_threshold: 0.65,
            free_threshold: 0.196,
            seed: 0,
            odometry_noise: crate::OdometryNoise::default(),
            comment: String::new(),
        }
    }
}

/// Odometry step uncertainty: per-axis translation σ = `translation_fraction`·|step| +
/// `translation_floor`; rotation σ = `rotation_fraction`·|dθ| + `rotation_per_metre`·|step| +
/// `rotation_floor`. The defaults describe ordinary wheel odometry (a few per cent of the
/// distance, about a degree per metre).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryUncertainty {
    pub translation_fraction: f64,
    pub translation_floor: f64,
    pub rotation_fraction: f64,
    pub rotation_per_metre: f64,
    pub rotation_floor: f64,
}

impl Default for OdometryUncertainty {
    fn default() -> Self {
        OdometryUncertainty {
            translation_fraction: 0.05,
            translation_floor: 0.005,
            rotation_fraction: 0.05,
            rotation_per_metre: 0.02,
            rotation_floor: 0.005,
        }
    }
}

impl OdometryUncertainty {
    /// (translation σ per axis, rotation σ) of the odometry step `step`.
    pub fn sigmas(&self, step: &Pose2) -> (f64, f64) {
        let d = step.x.hypot(step.y);
        (
            self.translation_fraction * d + self.translation_floor,
            self.rotation_fraction * ogm::wrap_angle(step.yaw).abs()
                + self.rotation_per_metre * d
                + self.rotation_floor,
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MapperConfigError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse {
        path: std::path::PathBuf,
        message: String,
    },
}

impl MapperConfig {
    /// Read a JSON config; missing keys keep their defaults, unknown keys are an error.
    pub fn load(path: &Path) -> Result<MapperConfig, MapperConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| MapperConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let cfg: MapperConfig =
            serde_json::from_str(&text).map_err(|e| MapperConfigError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        cfg.validate().map_err(|message| MapperConfigError::Parse {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<(), String> {
        let bad = |k: &str, want: &str| Err(format!("key {k}: expected {want}"));
        if !(self.resolution >= MIN_RESOLUTION_M && self.resolution < 10.0) {
            return bad("resolution", "a cell size in metres, 0.01 <= r < 10");
        }
        self.check_bounds()?;
        if !(self.hit_probability > 0.5 && self.hit_probability < 1.0) {
            return bad("hit_probability", "0.5 < p < 1");
        }
        if !(self.miss_probability > 0.0 && self.miss_probability < 0.5) {
            return bad("miss_probability", "0 < p < 0.5");
        }
        if !(self.min_probability > 0.0
            && self.min_probability < self.max_probability
            && self.max_probability < 1.0)
        {
            return bad("min_probability/max_probability", "0 < min < max < 1");
        }
        if !(self.render_miss_probability > 0.0 && self.render_miss_probability < 0.5) {
            return bad("render_miss_probability", "0 < p < 0.5");
        }
        if !(0.0..1.0).contains(&self.rescue_min_score) {
            return bad(
                "rescue_min_score",
                "0 <= s < 1 (0 disables the wide re-search)",
            );
        }
        if self.rescue_min_gain.is_nan() || self.rescue_min_gain < 1.0 {
            return bad("rescue_min_gain", "a score ratio of at least 1");
        }
        let u = &self.odometry_uncertainty;
        if !(u.translation_floor > 0.0 && u.rotation_floor > 0.0)
            || [
                u.translation_fraction,
                u.rotation_fraction,
                u.rotation_per_metre,
            ]
            .iter()
            .any(|v| v.is_nan() || *v < 0.0)
        {
            return bad(
                "odometry_uncertainty",
                "fractions >= 0 and floors > 0 (translation_floor in m, rotation_floor in rad)",
            );
        }
        if !(self.min_local_information_ratio > 0.0 && self.min_local_information_ratio <= 1.0) {
            return bad("min_local_information_ratio", "0 < r <= 1");
        }
        if !(self.match_information_scale >= 0.0 && self.search_window_sigmas >= 0.0) {
            return bad(
                "match_information_scale/search_window_sigmas",
                "numbers >= 0 (0 disables)",
            );
        }
        if self.num_range_data == 0 {
            return bad("num_range_data", "at least 1");
        }
        if self.max_range.is_nan() || self.max_range <= self.min_range {
            return bad("max_range", "greater than min_range");
        }
        self.global_refinement.validate()
    }

    /// Every length and search of the config within the limits of docs/reliability.md, so no
    /// allocation or loop is sized by an unchecked number.
    fn check_bounds(&self) -> Result<(), String> {
        let length = |k: &str, v: f64, max: f64| -> Result<(), String> {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(format!("key {k}: expected 0 to {max} m, found {v}"))
            }
        };
        length("min_range", self.min_range, MAX_RANGE_M)?;
        length("max_range", self.max_range, MAX_RANGE_M)?;
        length("max_free_ray", self.max_free_ray, MAX_RANGE_M)?;
        length("voxel_filter_size", self.voxel_filter_size, 10.0)?;
        let r = self.resolution;
        check_search("correlative", &self.correlative, r)?;
        check_search("rescue", &self.rescue, r)?;
        let s = &self.loop_closure.search;
        let bnb = CorrelativeParams {
            linear_search_window: s.linear_search_window,
            angular_search_window: s.angular_search_window,
            max_step_range: s.max_step_range,
            ..CorrelativeParams::default()
        };
        check_search("loop_closure.search", &bnb, r)?;
        if s.branch_and_bound_depth > 16 {
            return Err(format!(
                "key loop_closure.search.branch_and_bound_depth: expected at most 16, found {}",
                s.branch_and_bound_depth
            ));
        }
        length(
            "loop_closure.max_constraint_distance",
            self.loop_closure.max_constraint_distance,
            MAX_RANGE_M,
        )
    }

    pub(crate) fn logodds(&self) -> LogOddsParams {
        LogOddsParams {
            p_hit: self.hit_probability,
            p_miss: self.miss_probability,
            p_min: self.min_probability,
            p_max: self.max_probability,
        }
    }

    pub fn thresholds(&self) -> Thresholds {
        Thresholds {
            occupied: self.occupied_threshold,
            free: self.free_threshold,
        }
    }
}

/// The finest mapper cell size (metres).
pub const MIN_RESOLUTION_M: f64 = 0.01;
/// The longest range, free ray or search distance (metres) a config may give.
pub const MAX_RANGE_M: f64 = 1000.0;
/// The most poses one correlative or branch-and-bound search may score.
pub const MAX_SEARCH_CANDIDATES: f64 = 1e8;

/// A search window within bounds: ± 100 m, ± π, and at most [`MAX_SEARCH_CANDIDATES`] poses
/// at cell size `resolution` (the angular step is one cell of arc at `max_step_range`).
fn check_search(key: &str, p: &CorrelativeParams, resolution: f64) -> Result<(), String> {
    let (lin, ang, range) = (
        p.linear_search_window,
        p.angular_search_window,
        p.max_step_range,
    );
    if !(lin.is_finite() && (0.0..=100.0).contains(&lin)) {
        return Err(format!(
            "key {key}.linear_search_window: expected 0 to 100 m, found {lin}"
        ));
    }
    if !(ang.is_finite() && (0.0..=std::f64::consts::PI).contains(&ang)) {
        return Err(format!(
            "key {key}.angular_search_window: expected 0 to π rad, found {ang}"
        ));
    }
    if !(range.is_finite() && range > 0.0 && range <= MAX_RANGE_M) {
        return Err(format!(
            "key {key}.max_step_range: expected 0 < r <= {MAX_RANGE_M} m, found {range}"
        ));
    }
    let side = 2.0 * (lin / resolution).ceil() + 1.0;
    let angles = 2.0 * (ang * range / resolution).ceil() + 1.0;
    let n = side * side * angles;
    if n > MAX_SEARCH_CANDIDATES {
        return Err(format!(
            "key {key}: the window (± {lin} m, ± {ang} rad at {resolution} m/cell) is {n:.3e} candidate poses, over the limit of {MAX_SEARCH_CANDIDATES:e}"
        ));
    }
    Ok(())
}
