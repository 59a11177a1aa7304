//! Point-cloud readers: KITTI `.bin` (`kitti`), PLY (ascii / binary little and big endian,
//! `ply`), PCD (ascii, binary, binary_compressed, `pcd`) and folder sequences with timestamps
//! (`sequence`); `header` holds what PLY and PCD share.
//!
//! Readers return every point as stored (NaNs included: the filters drop non-finite points).
//! Only `x`, `y`, `z` are read; other properties or fields are skipped.

use std::path::{Path, PathBuf};

use super::Point;

mod header;
mod kitti;
mod pcd;
mod ply;
mod sequence;

pub use kitti::{kitti_bin_bytes, parse_kitti_bin};
pub use pcd::{parse_pcd, pcd_bytes};
pub use ply::{parse_ply, ply_bytes};
pub use sequence::{Frame, list_sequence};

#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {msg}")]
    Format { path: PathBuf, msg: String },
}

fn fmt_err(path: &Path, msg: impl Into<String>) -> CloudError {
    CloudError::Format {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

/// Reads a cloud, choosing the format from the extension (`bin`, `ply`, `pcd`).
pub fn read_cloud(path: &Path) -> Result<Vec<Point>, CloudError> {
    let bytes = std::fs::read(path).map_err(|source| CloudError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    match extension(path).as_deref() {
        Some("bin") => parse_kitti_bin(&bytes, path),
        Some("ply") => parse_ply(&bytes, path),
        Some("pcd") => parse_pcd(&bytes, path),
        _ => Err(fmt_err(
            path,
            "unknown point-cloud extension (expected .bin (KITTI), .ply or .pcd)",
        )),
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}

/// Is this a file [`read_cloud`] can read?
pub fn is_cloud_file(path: &Path) -> bool {
    matches!(extension(path).as_deref(), Some("bin" | "ply" | "pcd"))
}
