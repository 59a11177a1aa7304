//! map_server map files (PGM/PNG + YAML), atomic writes and PNG previews.
//!
//! Loading follows Nav2's `map_io.cpp` (`loadMapYaml` + `loadMapFromFile`) exactly; saving writes
//! the ROS map_saver trinary palette (free 254, occupied 0, unknown 205) with `free_thresh 0.196`
//! and `occupied_thresh 0.65`, which load back to the very same classes. See the README.

mod channels;
mod error;
mod jsonl;
mod map;
mod out_dir;
mod pixels;
mod preview;
mod seal;
mod yaml;

pub use channels::{
    TIME_DIR_SUFFIX, decode_time_png, encode_time_png, load_time_png, pixel_to_time,
    time_in_dataset, time_path_for, time_to_pixel,
};
pub use error::MapIoError;
pub use jsonl::{append_jsonl, truncate_jsonl};
pub use map::{
    MapFile, MapMode, MapParams, SaveOptions, load_image_as_map, load_map, save_map, save_prob_map,
};
pub use out_dir::{
    Claim, LOCK, MARKER, OutDir, OutDirError, claim_out_dir, marker_kind, pid_alive, temp_file_pid,
};
pub use pixels::encode_grey_png;
pub use preview::{Overlay, write_png_preview, write_png_preview_scaled};
pub use seal::{SEAL_LEN, SealError, seal, unseal};

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Put the finished folder `tmp` in place of `dir` (e.g. a training checkpoint): the previous
/// `dir` is renamed to `old` first and removed after the swap, so an interrupted swap leaves a
/// complete folder at `dir` or at `old`. The error names the path that failed.
pub fn replace_dir(tmp: &Path, dir: &Path, old: &Path) -> Result<(), (PathBuf, std::io::Error)> {
    fn at(p: &Path) -> impl FnOnce(std::io::Error) -> (PathBuf, std::io::Error) + '_ {
        move |e| (p.to_path_buf(), e)
    }
    if old.exists() {
        std::fs::remove_dir_all(old).map_err(at(old))?;
    }
    if dir.exists() {
        std::fs::rename(dir, old).map_err(at(dir))?;
    }
    std::fs::rename(tmp, dir).map_err(at(dir))?;
    if old.exists() {
        std::fs::remove_dir_all(old).map_err(at(old))?;
    }
    Ok(())
}

/// Write `bytes` to `path` atomically: a temporary file in the same directory, then a rename, so
/// readers see either the old file or the complete new one, never a half-written one. Parent
/// directories are created. No fsync: this protects against crashes of our process, not against
/// power loss.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> std::io::Result<()> {
    let path = path.as_ref();
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{}: not a file path", path.display()),
        )
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)?;
    refuse_non_file(path)?;
    let tmp = dir.join(temp_name(name));
    if let Err(e) = std::fs::write(&tmp, bytes) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(())
}

/// A rename would replace whatever is at `path`: refuse a folder, a device, a pipe or a socket
/// (a symlink is replaced itself, never what it points to).
fn refuse_non_file(path: &Path) -> std::io::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !(m.is_file() || m.file_type().is_symlink()) => Err(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            format!(
                "{}: exists and is not a regular file; refusing to replace it",
                path.display()
            ),
        )),
        _ => Ok(()),
    }
}

/// A hidden sibling name unique within this process (pid + counter) and across processes (pid).
fn temp_name(name: &std::ffi::OsStr) -> std::ffi::OsString {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut s = std::ffi::OsString::from(".");
    s.push(name);
    s.push(format!(".tmp.{}.{}", std::process::id(), n));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_atomic_creates_parents_and_replaces_without_leftovers() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b/c.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let entries: Vec<_> = std::fs::read_dir(dir.path().join("a/b"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(entries.len(), 1, "temp files left behind: {entries:?}");
    }

    #[test]
    fn write_atomic_rejects_a_directory_path() {
        assert!(write_atomic("/", b"x").is_err());
    }

    #[test]
    fn write_atomic_never_replaces_a_folder_or_a_device() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("sub");
        std::fs::create_dir(&sub).unwrap();
        std::fs::write(sub.join("keep"), b"k").unwrap();
        let e = write_atomic(&sub, b"x").unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        assert!(sub.join("keep").is_file());
        assert!(write_atomic("/dev/null", b"x").is_err());
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temp left"
        );
    }
}
