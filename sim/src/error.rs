use thiserror::Error;

/// Everything that can go wrong building or running a simulation.
#[derive(Debug, Error)]
pub enum SimError {
    #[error("config key `{key}`: {message}")]
    Config { key: String, message: String },
    #[error("{source_name}: key `{key}`: {message}")]
    ConfigIn {
        source_name: String,
        key: String,
        message: String,
    },
    #[error("{source_name}: line {line}: invalid simulator config: {message}")]
    Parse {
        source_name: String,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("plan {plan}: {message}")]
    Plan { plan: String, message: String },
    #[error(
        "plan {plan}: a {width}×{height} grid at {resolution} m/cell has {cells} cells, more than max_cells = {max_cells}; use a coarser resolution_m or raise max_cells"
    )]
    TooLarge {
        plan: String,
        width: u64,
        height: u64,
        resolution: f64,
        cells: u64,
        max_cells: u64,
    },
    #[error(
        "plan {plan}: no free position with {clearance} m clearance for a robot of radius {radius} m (tried {tries} samples)"
    )]
    NoFreeSpace {
        plan: String,
        radius: f64,
        clearance: f64,
        tries: usize,
    },
    #[error("plan {plan}: start pose ({x}, {y}) collides or lies outside the plan")]
    BadStart { plan: String, x: f64, y: f64 },
}

impl SimError {
    pub(crate) fn config(key: &str, message: String) -> Self {
        SimError::Config {
            key: key.to_string(),
            message,
        }
    }
}
