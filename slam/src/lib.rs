//! LiDAR SLAM runtime, 2-D: CARMEN readers, motion filter, scan-to-submap matching (real-time
//! correlative search + Gauss–Newton refinement on the interpolated grid), submaps on
//! `ogm::LogOddsGrid`, branch-and-bound loop closure, a sparse SE(2) pose graph, map rendering
//! and the Kümmerle relation metric.
//!
//! # For front ends (the 3-D LiDAR pipeline included)
//! Turn each sweep into a [`LaserScan`] (ranges, angles, `range_max` for "no return", timestamp,
//! `odom` = `world_from_sensor` guess) and feed it to a [`Mapper2d`]:
//! ```ignore
//! let mut mapper = slam::Mapper2d::new(slam::MapperConfig::default());
//! for scan in scans {
//!     // Returns the corrected world_from_sensor pose, or None when the motion filter dropped it.
//!     let pose = mapper.insert(&scan, scan.odom);
//! }
//! let result = mapper.finish();          // final loop closure + optimisation
//! let grid = result.render(&config);     // LogOddsGrid re-rendered from optimised poses
//! ```
//! The odometry guess only needs to be consistent between scans (its increments are used).
//!
//! # Modules
//! * [`carmen`]: CARMEN laser logs (FLASER/RAWLASER/ODOM) into [`LaserScan`]s.
//! * [`recording`]: ROS 1 bags, rosbag2 `.db3` and MCAP: LaserScan, Odometry, TF, PointCloud2.
//! * [`lidar3d`]: 3-D clouds (KITTI, PLY, PCD), filters, GICP odometry, clouds to 2-D scans.
//! * [`mapper`]: the 2-D mapper ([`Mapper2d`]): motion filter, local matching, submaps, loop search.
//! * [`matcher`]: correlative search and Gauss–Newton refinement of a scan on a grid.
//! * [`bnb`]: branch-and-bound loop-closure search on precomputed grids.
//! * [`submap`]: a submap's log-odds grid and its probability view.
//! * [`posegraph`]: the sparse SE(2) pose graph and its robust optimisation.
//! * [`bundle`]: global scan-to-map refinement after the pose graph.
//! * [`odometry`]: seeded odometry noise models (Thrun's, and the benchmark's per-step one).
//! * [`trajectory`]: timed poses, TUM/CSV reading and writing.
//! * [`metrics`]: Kümmerle relation errors, ATE, a map against its truth.
//! * [`benchmark`]: a corrected log mapped from seeded noisy odometry and scored.
//! * [`scan_run`]: a map run of a scan stream with its watchers (cleaner, MCAP), files and report.
//! * [`cleaning`]: the cleaning stage's thread around any [`MapCleaner`] (the binary's is the GAN).

pub mod benchmark;
pub mod bnb;
pub mod bundle;
pub mod carmen;
pub mod cleaning;
mod file_error;
pub mod lidar3d;
pub mod mapper;
pub mod matcher;
pub mod metrics;
pub mod odometry;
pub mod posegraph;
pub mod recording;
pub mod scan_run;
pub mod submap;
pub mod trajectory;

pub use carmen::{CarmenLog, LaserScan, ReadOptions, read_log};
pub use cleaning::{BackgroundCleaner, MapCleaner};
pub use file_error::FileError;
pub use mapper::{Mapper2d, MapperConfig, MapperStats};
pub use odometry::{NoiseModel, OdometryNoise};
pub use posegraph::PoseGraph;
pub use recording::{Recording, RecordingError, RecordingOptions, read_recording};
pub use submap::Submap;
pub use trajectory::Trajectory;

/// Clock offset of the GMapping-corrected Intel log (`intel.gfs.log`, rebased to 0) onto the
/// Unix timestamps of `intel.relations`: `t_unix = t_gfs + 976052857.337` (real_data.md §1.4).
pub const INTEL_GFS_TO_UNIX: f64 = 976_052_857.337;
