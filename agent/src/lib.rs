//! Exploration policies (random, frontier, learned) and the paired-dataset generator.
//!
//! * [`Policy`]: one discrete action per [`Observation`] (the robot's observed map and its
//!   estimated pose); [`PolicyKind::parse`] picks `random`, `frontier` or `learned:PATH`.
//! * [`augment`]: rotations, crops and resizing applied identically to an erroneous/clean pair.
//! * [`seed`]: stable per-sample seeds.

pub mod augment;
mod error;
pub mod frontier;
mod policy;
pub mod random;
pub mod seed;

pub use error::AgentError;
pub use frontier::{FrontierParams, FrontierPolicy};
pub use policy::{Observation, Policy, PolicyKind, RobotSpec};
pub use random::RandomPolicy;

/// The simulator's discrete actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Action {
    Forward,
    /// Turn counter-clockwise.
    Left,
    /// Turn clockwise.
    Right,
}
