//! 3-D LiDAR front end: DLO (Direct LiDAR Odometry) without IMU.
//!
//! The pipeline per scan, as in `vectr-ucla/direct_lidar_odometry` (see the README):
//!
//! 1. [`io`] reads a cloud (KITTI `.bin`, PLY, PCD incl. `binary_compressed`) or a folder sequence;
//! 2. [`filter`] removes the sensor's own body with DLO's crop *cube* (L∞ ≤ half-size) and
//!    voxelises (centroid per voxel);
//! 3. [`cov`] computes plane-regularised per-point covariances from k nearest neighbours;
//! 4. [`gicp`] aligns source to target (GICP, Levenberg–Marquardt on SE(3), left update);
//! 5. [`odometry`] runs scan-to-scan, then scan-to-submap from that guess, with keyframes and a
//!    submap rebuilt only when its keyframe set changes;
//! 6. [`scan2d`] turns the levelled cloud into a `LaserScan` by azimuth binning and projects the
//!    pose to SE(2) for the 2-D grid.
//!
//! Points are stored as `[f32; 3]` (sensor precision); all geometry is done in `f64`.
//! Transforms are named `a_from_b` (`nalgebra::Isometry3<f64>`).

pub mod config;
pub mod cov;
pub mod filter;
pub mod gicp;
pub mod io;
pub mod keymap;
pub mod lzf;
pub mod nngrid;
pub mod odometry;
pub mod pipeline;
pub mod scan2d;

pub use config::Lidar3dConfig;
pub use cov::CovCloud;
pub use filter::{crop_box, voxel_grid};
pub use gicp::{GicpParams, GicpResult, align};
pub use io::{CloudError, Frame, list_sequence, read_cloud};
pub use odometry::{FrameStats, Odometry, OdometryConfig};
pub use scan2d::{LaserScan, ScanParams, cloud_to_scan, project_pose};

/// One point in metres.
pub type Point = [f32; 3];
