//! The PseudoSLAM rewrite: world, robot, laser, SLAM error models and observed-map building.
//!
//! ```text
//! World::from_plan(&plan, &cfg, seed)      ground truth, clean map, wall segments, furniture
//! Simulator::new(world, &cfg, seed)        robot + laser + error models + the maps of an episode
//!   .step(Action::Forward) / .move_to(pose) -> StepResult { moved, newly_observed_cells, .. }
//!   .observed_map()  .error_free_map()  .clean_map()     (same frame and size)
//!   .true_pose()  .estimated_pose()  .coverage()  .error_params()
//! ```
//!
//! # Modules
//! * `world`: one plan's ground-truth raster, clean map, wall segments and furniture.
//! * `segments`: wall segments with a grid index: exact ray casting, disc distances.
//! * `simulator`: robot motion, laser scans, error models and the three maps of an episode.
//! * `error_models`: the paper's five SLAM errors, drawn per episode, applied per scan.
//! * `mapping`: observed-map building (log-odds fusion or PseudoSLAM's overwrite).
//! * `clutter`, [`people`], `doors`: the real-map look (leg dots and shelves, walkers, open doors).
//! * `pixel`: the PseudoSLAM pixel engine's fast paths and the beam-direction cache.
//! * `config`: the JSON config and its validation; `error`: [`SimError`].
//! * [`output`]: writing one episode (maps, trajectories, drawn errors, preview).
//! * [`vlp16`]: a synthetic Velodyne VLP-16 in the plan extruded to 3-D.
//! * [`bench`]: simulator speed (`ganslam bench --what sim`).

pub mod bench;
mod clutter;
mod config;
mod doors;
mod error;
mod error_models;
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
pub use error_models::{ErrorEvent, ErrorParams};
pub use mapping::MapBuilder;
pub use segments::{RayHit, Segment, SegmentIndex};
pub use simulator::{Action, Scan, Simulator, StepResult, TrajectoryPoint, random_actions};
pub use world::{World, fill_polygon};
