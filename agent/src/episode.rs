//! One exploration episode: a policy drives the simulator for a step budget.
use ogm::TrinaryGrid;
use serde::{Deserialize, Serialize};
use sim::{ErrorParams, SimConfig, Simulator, TrajectoryPoint, World};

use crate::policy::{Observation, PolicyKind, RobotSpec};
use crate::{AgentError, FrontierParams};

/// What to run: which policy, how many steps, and how strong the errors are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// `random`, `frontier` or `learned:PATH`.
    pub policy: String,
    /// Step budget (discrete actions).
    pub steps: usize,
    /// Multiplies every error model's `severity` of the simulator config (0 = error-free).
    pub severity: f64,
}

/// The outcome of one episode.
#[derive(Clone, Debug)]
pub struct Episode {
    pub policy: String,
    /// Actions taken (≤ budget; fewer when the policy finished early).
    pub steps: usize,
    /// The policy reported that nothing is left to explore.
    pub finished: bool,
    /// A forward step hit an obstacle at least once.
    pub crashed: bool,
    /// Observed fraction of the plan's free area (error-free map).
    pub coverage: f64,
    /// The erroneous SLAM map (estimated poses, all error models).
    pub observed: TrinaryGrid,
    /// When each cell of `observed` was first observed, as a fraction of the run (NaN where
    /// never): the time channel ([`sim::MapBuilder::first_seen`]).
    pub first_seen: ogm::ProbGrid,
    /// The same exploration mapped with true poses and no errors.
    pub error_free: TrinaryGrid,
    /// The complete clean map of the plan (same frame and size).
    pub clean: TrinaryGrid,
    pub trajectory_true: Vec<TrajectoryPoint>,
    pub trajectory_estimated: Vec<TrajectoryPoint>,
    /// Every error parameter drawn for the episode.
    pub errors: ErrorParams,
}

/// The robot geometry policies plan with, from a simulator config.
pub fn robot_spec(cfg: &SimConfig) -> RobotSpec {
    RobotSpec {
        radius: cfg.robot.radius_m,
        step_linear: cfg.robot.step_m,
        step_angular: cfg.robot.turn_deg.to_radians(),
    }
}

/// A simulator config with every error model's severity multiplied by `severity`.
pub fn scaled_errors(cfg: &SimConfig, severity: f64) -> SimConfig {
    let mut c = cfg.clone();
    let e = &mut c.errors;
    e.sensor_noise.severity *= severity;
    e.odometry.severity *= severity;
    e.heading.severity *= severity;
    e.glass.severity *= severity;
    e.pseudoslam.severity *= severity;
    c
}

/// Run one episode on `world` (a clone is simulated; the world can be reused).
/// `seed` drives the simulator (start pose, error draws, noise) and the policy.
pub fn run_episode(
    world: &World,
    sim_cfg: &SimConfig,
    spec: &AgentSpec,
    frontier: &FrontierParams,
    seed: u64,
) -> Result<Episode, AgentError> {
    let kind = PolicyKind::parse(&spec.policy)?;
    let cfg = scaled_errors(sim_cfg, spec.severity);
    let mut policy = kind.build(robot_spec(&cfg), frontier, crate::seed::sub_seed(seed, 1))?;
    let mut sim =
        Simulator::new(world.clone(), &cfg, crate::seed::sub_seed(seed, 0)).map_err(|e| {
            AgentError::Sim {
                plan: world.plan_id().to_string(),
                msg: e.to_string(),
            }
        })?;
    let mut last_ok = true;
    let mut steps = 0;
    while steps < spec.steps {
        let obs = Observation {
            map: sim.observed_grid(),
            pose: sim.estimated_pose(),
            last_ok,
        };
        let action = policy.act(&obs);
        if policy.finished() {
            break;
        }
        let r = sim.step(action);
        last_ok = !r.blocked;
        steps += 1;
    }
    Ok(Episode {
        policy: kind.name(),
        steps,
        finished: policy.finished(),
        crashed: sim.crashed(),
        coverage: sim.coverage(),
        observed: sim.observed_map(),
        first_seen: sim.observed_builder().first_seen(),
        error_free: sim.error_free_map(),
        clean: sim.clean_map(),
        trajectory_true: sim.trajectory_true().to_vec(),
        trajectory_estimated: sim.trajectory_estimated().to_vec(),
        errors: sim.error_params().clone(),
    })
}
