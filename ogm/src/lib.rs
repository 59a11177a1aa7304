//! Occupancy grid maps shared by the simulator, the GAN and the mapper.
//!
//! * [`Grid`]: a dense 2-D raster with map_server geometry ([`GridMeta`]): cell `(ix, iy)` covers
//!   `[origin + ix·res, origin + (ix+1)·res)` in x and likewise in y, **row 0 at the bottom**
//!   (y up), exactly as `nav_msgs/OccupancyGrid`. Images are written top row first, so the I/O
//!   layer flips rows.
//! * [`Cell`]: trinary `Unknown | Free | Occupied`; [`ProbGrid`] holds occupancy probabilities
//!   with `NaN` for never observed.
//! * [`LogOddsGrid`]: log-odds fusion of rays (hit / miss / clamps), used by both simulator and mapper.
//! * [`shared_data`]: the path of the optional real data used by tests and benchmarks.
//! * [`regions`]: 4-neighbours and 4-connected components of masks.
//! * [`align`]: similarity registration of a clean plan onto a map of the same building.
//! * [`io`]: map_server PGM/PNG + YAML reading and writing; [`metrics`]: IoU, precision/recall,
//!   boundary F1 and the floor-plan scorecard.

pub mod align;
mod cell;
mod grid;
pub mod io;
mod logodds;
pub mod metrics;
mod raycast;
pub mod regions;
pub mod shared_data;

pub use cell::{Cell, Thresholds};
pub use grid::{Grid, GridMeta, MAX_CELLS, Pose2, ProbGrid, TrinaryGrid, check_cells, wrap_angle};
pub use logodds::{LogOddsGrid, LogOddsParams, logit, scan_fraction, sigmoid};
pub use raycast::{RayCells, line_cells, ray_cells};
