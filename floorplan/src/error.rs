use std::path::PathBuf;

/// Everything that can go wrong while vectorising a map, writing its plan or scoring it.
#[derive(Debug, thiserror::Error)]
pub enum VectorError {
    #[error("{what}: the map has no cells (width {width}, height {height})")]
    EmptyMap {
        what: String,
        width: usize,
        height: usize,
    },
    #[error(
        "{what}: no free space to vectorise ({unknown} unknown, {occupied} occupied, 0 free cells \
         after removing free specks under {min_area_m2} m²); expected a map with explored free space"
    )]
    NoFreeSpace {
        what: String,
        unknown: usize,
        occupied: usize,
        min_area_m2: f64,
    },
    #[error("{what}: resolution {resolution} m/cell; expected a positive finite number")]
    BadResolution { what: String, resolution: f64 },
    #[error("option {key}: {msg}")]
    Option { key: &'static str, msg: String },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Map(#[from] ogm::io::MapIoError),
    #[error("{}: {msg}", path.display())]
    Truth { path: PathBuf, msg: String },
}
