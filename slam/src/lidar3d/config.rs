//! The `configs/slam/vlp16.json` preset: odometry, 3-D→2-D binning and the 2-D grid.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::odometry::OdometryConfig;
use super::scan2d::ScanParams;

/// Everything the 3-D front end needs; every key is optional (defaults as documented on each
/// struct) and unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lidar3dConfig {
    pub odometry: OdometryConfig,
    pub scan: ScanParams,
    /// Seconds between frames when the folder has no timestamps.
    pub default_period: f64,
}

impl Default for Lidar3dConfig {
    fn default() -> Self {
        Lidar3dConfig {
            odometry: OdometryConfig::default(),
            scan: ScanParams::default(),
            default_period: 0.1,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CloudConfigError {
    #[error("{path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: line {line}, column {column}: {msg}")]
    Parse {
        path: std::path::PathBuf,
        line: usize,
        column: usize,
        msg: String,
    },
}

impl Lidar3dConfig {
    /// Reads a JSON preset. If the file has a top-level `"lidar3d"` object, that object is used
    /// (so one mapper config can hold several sections); otherwise the whole file.
    pub fn load(path: &Path) -> Result<Self, CloudConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| CloudConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, CloudConfigError> {
        let perr = |e: serde_json::Error| CloudConfigError::Parse {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        };
        let v: serde_json::Value = serde_json::from_str(text).map_err(perr)?;
        let section = match v.get("lidar3d") {
            Some(s) => s.clone(),
            None => v,
        };
        serde_json::from_value(section).map_err(perr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A key left out of a `"s2s"`/`"s2m"` object takes `GicpParams::default()` (small_gicp's
    /// values), not the odometry's DLO defaults, so the shipped preset must spell them out.
    #[test]
    fn shipped_preset_odometry_is_the_code_default() {
        let preset = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/slam/vlp16.json");
        let cfg = Lidar3dConfig::load(&preset).expect("configs/slam/vlp16.json");
        assert_eq!(cfg.odometry, OdometryConfig::default());
    }
}
