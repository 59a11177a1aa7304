//! A map file in, a folder of plan files out: what `ganslam vectorize` calls.
use std::path::{Path, PathBuf};

use ogm::TrinaryGrid;
use ogm::io::{MapParams, load_image_as_map, load_map};

use crate::{VectorError, VectorOptions, VectorPlan, export, vectorize};

/// A map_server YAML, or a bare PNG/PGM at `resolution` m/cell, as trinary cells.
pub fn load_grid(path: &Path, resolution: f64) -> Result<TrinaryGrid, VectorError> {
    let is_yaml = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "yaml" | "yml"));
    let map = if is_yaml {
        load_map(path)?
    } else {
        load_image_as_map(path, &MapParams::new(resolution))?
    };
    Ok(map.to_trinary())
}

/// Vectorise `map` and write `plan.geojson`, `plan.svg` and `plan.dxf` into `out`. Nothing is
/// written when the map cannot be vectorised.
pub fn vectorize_to_dir(
    map: &Path,
    resolution: f64,
    out: &Path,
    opts: &VectorOptions,
) -> Result<(VectorPlan, Vec<PathBuf>), VectorError> {
    let grid = load_grid(map, resolution)?;
    let plan = vectorize(&grid, &map.display().to_string(), opts)?;
    let files = export::write_all(&plan, out)?;
    Ok((plan, files))
}
