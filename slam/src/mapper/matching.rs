//! Local SLAM's scan-to-submap match: the correlative search around the odometry prediction
//! (searched again in a wide window when weak), then the continuous refinement.
use ogm::Pose2;

use super::MapperConfig;
use crate::matcher::{CorrelativeParams, correlative_match, refine, scan_information, solve3};
use crate::posegraph::Mat3;
use crate::submap::ProbabilityView;

/// The matched pose of a scan in the local-SLAM frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalMatch {
    pub pose: Pose2,
    /// Score of the correlative match (mean probability of the hits; 0 without one).
    pub score: f64,
    /// The low-score wide search ran and its result was taken.
    pub rescued: bool,
    /// Information of `pose` (match and odometry fused, 1/m² and 1/rad², world axes); zero
    /// without fusion.
    pub information: Mat3,
}

/// Largest local search window the odometry uncertainty may ask for.
const MAX_LINEAR_WINDOW: f64 = 1.0;
const MAX_ANGULAR_WINDOW: f64 = 0.6;

/// The correlative window for an odometry step: the configured one, grown to
/// `search_window_sigmas` odometry σ (capped).
fn window_for(cfg: &MapperConfig, sigmas: (f64, f64)) -> CorrelativeParams {
    let k = cfg.search_window_sigmas;
    let c = cfg.correlative;
    CorrelativeParams {
        linear_search_window: c
            .linear_search_window
            .max((k * sigmas.0).min(MAX_LINEAR_WINDOW)),
        angular_search_window: c
            .angular_search_window
            .max((k * sigmas.1).min(MAX_ANGULAR_WINDOW)),
        ..c
    }
}

/// Fuse the match `matched` (information `h`) with the odometry prediction (information
/// `odom`): each direction moves towards the prediction as far as the match leaves it
/// unconstrained, so a featureless corridor's length follows the odometry.
fn fuse(matched: &Pose2, h: &Mat3, predicted: &Pose2, odom: &Mat3) -> (Pose2, Mat3) {
    let mut a = *h;
    for r in 0..3 {
        for c in 0..3 {
            a[r][c] += odom[r][c];
        }
    }
    let d = [
        predicted.x - matched.x,
        predicted.y - matched.y,
        ogm::wrap_angle(predicted.yaw - matched.yaw),
    ];
    let rhs = [odom[0][0] * d[0], odom[1][1] * d[1], odom[2][2] * d[2]];
    match solve3(&a, &rhs) {
        Some(x) => (
            Pose2::new(
                matched.x + x[0],
                matched.y + x[1],
                ogm::wrap_angle(matched.yaw + x[2]),
            ),
            a,
        ),
        None => (*matched, a),
    }
}

/// Match `matching` (sensor-frame points) in `view` around the odometry prediction.
pub fn match_scan(
    cfg: &MapperConfig,
    view: &ProbabilityView,
    matching: &[(f64, f64)],
    predicted: &Pose2,
    step: &Pose2,
) -> LocalMatch {
    let predicted = *predicted;
    let sigmas = cfg.odometry_uncertainty.sigmas(step);
    let window = window_for(cfg, sigmas);
    let (mut match_score, mut rescued) = (0.0, false);
    let outside = cfg.min_probability as f32;
    let start = if cfg.use_correlative_matching {
        match correlative_match(view, matching, &predicted, &window, outside) {
            Some((p, s)) if s < cfg.rescue_min_score => {
                // Take the wide result only when it scores clearly better.
                match correlative_match(view, matching, &predicted, &cfg.rescue, outside) {
                    Some((w, ws)) if ws > s * cfg.rescue_min_gain => {
                        match_score = ws;
                        rescued = true;
                        w
                    }
                    _ => {
                        // A weak match that is not clearly better than the odometry
                        // guess itself is ambiguous (corridors, clutter): keep the guess.
                        let at_guess = CorrelativeParams {
                            linear_search_window: 0.0,
                            angular_search_window: 0.0,
                            ..window
                        };
                        let s0 = correlative_match(view, matching, &predicted, &at_guess, outside)
                            .map_or(0.0, |r| r.1);
                        if s > s0 * cfg.rescue_min_gain {
                            match_score = s;
                            p
                        } else {
                            match_score = s0;
                            predicted
                        }
                    }
                }
            }
            Some((p, s)) => {
                match_score = s;
                p
            }
            None => predicted,
        }
    } else {
        predicted
    };
    let matched = refine(view, matching, &start, &start, &cfg.refine, outside);
    if cfg.match_information_scale <= 0.0 {
        return LocalMatch {
            pose: matched,
            score: match_score,
            rescued,
            information: [[0.0; 3]; 3],
        };
    }
    let mut h = scan_information(
        view,
        matching,
        &matched,
        cfg.refine.occupied_space_weight,
        outside,
    );
    for row in &mut h {
        for v in row {
            *v *= cfg.match_information_scale;
        }
    }
    // A heading the match moved by many odometry σ is an odometry outlier (a slipping
    // in-place turn), not noise: its weight falls off as (3σ / error)², as a robust kernel's.
    let turn_sigmas = ogm::wrap_angle(predicted.yaw - matched.yaw).abs() / sigmas.1;
    let turn_weight = (3.0 / turn_sigmas.max(3.0)).powi(2);
    let odom = [
        [1.0 / (sigmas.0 * sigmas.0), 0.0, 0.0],
        [0.0, 1.0 / (sigmas.0 * sigmas.0), 0.0],
        [0.0, 0.0, turn_weight / (sigmas.1 * sigmas.1)],
    ];
    let (pose, information) = fuse(&matched, &h, &predicted, &odom);
    LocalMatch {
        pose,
        score: match_score,
        rescued,
        information,
    }
}
