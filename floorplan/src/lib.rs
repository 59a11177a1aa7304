//! Vector floor plans from occupancy grids.
//!
//! [`vectorize`] turns a trinary map into geometry in metres in the map frame:
//!
//! * [`walls`]: the free space as closed rings along cell edges, each edge labelled with what
//!   lies beyond it (a wall, or unknown / the map's edge);
//! * [`segments`]: straight pieces fitted to those rings (total least squares on the boundary),
//!   snapped to the map's dominant directions where the walls are near-Manhattan but never
//!   forced, collinear pieces merged, short openings between walls closed;
//! * [`rooms`]: morphological room segmentation on the distance transform (erode until rooms
//!   come apart, record them, grow them back) and the door openings between rooms;
//! * [`export`]: GeoJSON, SVG (millimetres, one group per layer) and ASCII DXF R12;
//! * [`score`]: polygon IoU, wall-segment F1, corner F1 and room-count error against a true
//!   polygon; [`truth`]: a HouseExpo plan polygon moved into a sample's frame, stored as GeoJSON.

mod dataset;
mod error;
pub mod export;
mod plan;
pub mod rooms;
mod run;
pub mod score;
pub mod segments;
pub mod truth;
pub mod walls;

pub use dataset::{DatasetScores, SourceSummary, score_dataset};
pub use error::VectorError;
pub use plan::{Door, Room, VectorOptions, VectorPlan, Wall, vectorize};
pub use run::{load_grid, vectorize_to_dir};
