//! Writing a [`VectorPlan`](crate::VectorPlan): GeoJSON, SVG and ASCII DXF R12.
pub mod dxf;
pub mod geojson;
pub mod svg;

use std::path::{Path, PathBuf};

use crate::{VectorError, VectorPlan};

/// Write `plan.geojson`, `plan.svg` and `plan.dxf` into `dir` (each atomically); the paths.
pub fn write_all(plan: &VectorPlan, dir: &Path) -> Result<Vec<PathBuf>, VectorError> {
    let files = [
        ("plan.geojson", geojson::to_string(plan)),
        ("plan.svg", svg::to_string(plan)),
        ("plan.dxf", dxf::to_string(plan)),
    ];
    let mut out = Vec::new();
    for (name, text) in files {
        let path = dir.join(name);
        ogm::io::write_atomic(&path, text.as_bytes()).map_err(|source| VectorError::Io {
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}
