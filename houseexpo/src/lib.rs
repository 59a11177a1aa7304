//! HouseExpo floor plans: JSON model, validation, loading (file, folder, json.tar.gz) and rasterizing.
//!
//! * `source`: where plans come from (a JSON file, a folder, the streamed `json.tar.gz`) and
//!   the official splits ([`PlanSource`]).
//! * `validate`: finite numbers, a safe id, ≥ 3 vertices, a matching bbox, no crossing edges.
//! * `raster`: rasterizing with the original HouseExpo lattice rule ([`rasterize`]).
//! * `error`: [`PlanError`], for reading, parsing, validating and rasterizing.
//!
//! ```no_run
//! use houseexpo::{PlanSource, RasterOptions, Split, rasterize};
//! let source = PlanSource::open("json.tar.gz")?.with_split(Split::Test)?;
//! for item in source.iter() {
//!     match item {
//!         Ok((name, plan)) => {
//!             let grid = rasterize(&plan, &RasterOptions::default())?;
//!             println!("{name}: {} × {}", grid.width(), grid.height());
//!         }
//!         Err(e) => eprintln!("skipped: {e}"),
//!     }
//! }
//! # Ok::<(), houseexpo::PlanError>(())
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

mod error;
mod raster;
mod source;
mod validate;

pub use error::PlanError;
pub use raster::{FillRule, RasterOptions, lattice_polygon, pick_count, rasterize};
pub use source::{PlanSource, RawPlan, Split, SplitLists};
pub use validate::{BBOX_TOL_M, MAX_COORD_M};

/// One HouseExpo plan: a single polygon of free space (metres) plus room-category boxes.
/// Coordinates are used as world coordinates unchanged (x right, y up).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Polygon vertices `[x, y]` in metres; the closing edge is implicit.
    pub verts: Vec<[f64; 2]>,
    /// 32-hex-digit house id, equal to the file name.
    pub id: String,
    /// Category → list of boxes `[x1, y1, x2, y2]` (labels, not walls).
    pub room_category: BTreeMap<String, Vec<[f64; 4]>>,
    pub room_num: u32,
    pub bbox: BBox,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BBox {
    pub min: [f64; 2],
    pub max: [f64; 2],
}

/// A wall segment `(start, end)` in metres.
pub type Segment = ([f64; 2], [f64; 2]);

impl Plan {
    /// Parse and validate a plan's JSON; `file` names it in errors.
    pub fn from_json_slice(bytes: &[u8], file: &str) -> Result<Plan, PlanError> {
        let plan: Plan = serde_json::from_slice(bytes).map_err(|e| PlanError::json(file, &e))?;
        plan.validate(file)?;
        Ok(plan)
    }

    /// Read, parse and validate one JSON file.
    pub fn load(path: impl AsRef<Path>) -> Result<Plan, PlanError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| PlanError::Io {
            file: path.display().to_string(),
            source,
        })?;
        Plan::from_json_slice(&bytes, &path.display().to_string())
    }

    /// The polygon's edges in metres, closing edge (last → first vertex) included: the walls
    /// for exact ray casting.
    pub fn segments(&self) -> Vec<Segment> {
        let n = self.verts.len();
        (0..n)
            .map(|i| (self.verts[i], self.verts[(i + 1) % n]))
            .collect()
    }

    /// Signed shoelace area in m² (negative = clockwise in the y-up frame, as all HouseExpo
    /// plans are).
    pub fn signed_area(&self) -> f64 {
        self.segments()
            .iter()
            .map(|(a, b)| a[0] * b[1] - b[0] * a[1])
            .sum::<f64>()
            / 2.0
    }
}
