//! HouseExpo floor plans: JSON model, validation, loading (file, folder, json.tar.gz) and rasterizing.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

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
