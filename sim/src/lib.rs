//! The PseudoSLAM rewrite: world, robot, laser, SLAM error models and observed-map building.
//!
//! ```text
//! World::from_plan(&plan, &cfg, seed)      ground truth, clean map, wall segments, furniture
//! Simulator::new(world, &cfg, seed)        robot + laser + error models + the maps of an episode
//!   .step(Action::Forward) / .move_to(pose) -> StepResult { moved, newly_observed_cells, .. }
//!   .observed_map()  .error_free_map()  .clean_map()     (same frame and size)
//!   .true_pose()  .estimated_pose()  .coverage()  .error_params()
//! ```

pub mod bench;
mod clutter;
mod config;
mod doors;
mod error;
mod errors;
mod mapping;
pub mod output;
pub mod people;
mod pixel;
mod segments;
mod simulator;
pub mod vlp16;
mod world;

pub use clutter::{ClutterConfig, ClutterCounts};
pub use config::{
    Engine, ErrorConfig, FurnitureConfig, GlassConfig, HeadingConfig, LaserConfig, MapConfig,
    MapUpdate, OdometryConfig, Param, PeopleConfig, PseudoslamErrorConfig, RobotConfig,
    SensorNoiseConfig, SimConfig, StartConfig,
};
pub use doors::DoorOpening;
pub use error::SimError;
pub use errors::{ErrorEvent, ErrorParams};
pub use mapping::MapBuilder;
pub use segments::{RayHit, Segment, SegmentIndex};
pub use simulator::{Action, Scan, Simulator, StepResult, TrajectoryPoint, random_actions};
pub use world::{World, fill_polygon};
