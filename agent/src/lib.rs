//! Exploration policies (random, frontier, learned) and the paired-dataset generator.
//!
//! * [`Policy`]: one discrete action per [`Observation`] (the robot's observed map and its
//!   estimated pose); [`PolicyKind::parse`] picks `random`, `uniform`, `frontier` or `learned:PATH`.
//! * [`augment`]: rotations, crops and resizing applied identically to an erroneous/clean pair.
//! * [`episode`]: a policy driving the simulator for a step budget.
//! * [`eval`]: coverage of policies over plans (`ganslam eval-agent`).
//! * [`generate`]: the paired-dataset generator (`ganslam generate`).
//! * [`learned`]: the PPO-trained exploration agent (`ganslam train-agent`, `learned:PATH`).
//! * [`realism`]: SSIM of simulated maps of a drawn plan against a real map of the building.
//! * [`seed`]: stable per-sample seeds.
//! * [`survey3d`]: a synthetic VLP-16 survey of a plan with its ground truth (`ganslam simulate-3d`).

pub mod augment;
pub mod episode;
mod error;
pub mod eval;
pub mod frontier;
pub mod generate;
pub mod learned;
mod policy;
pub mod random;
pub mod realism;
pub mod seed;
pub mod survey3d;

pub use episode::{AgentSpec, Episode, run_episode};
pub use error::AgentError;
pub use frontier::{FrontierParams, FrontierPolicy};
pub use generate::{GenerateConfig, Resolved, RunOptions, Summary, generate, select_plans};
pub use policy::{Observation, Policy, PolicyKind, RobotSpec};
pub use random::RandomPolicy;

/// The simulator's discrete actions (`Left` turns counter-clockwise).
pub use sim::Action;
