//! Where the optional real data lives (`../shared/data/` beside the workspace, or
//! `$GANSLAM_SHARED_DATA`): the one place tests, benchmarks and examples take that path from.
use std::path::PathBuf;

/// The shared data folder, if present.
pub fn root() -> Option<PathBuf> {
    let dir = match std::env::var_os("GANSLAM_SHARED_DATA") {
        Some(d) => PathBuf::from(d),
        // ogm sits one level below the workspace root.
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
    };
    dir.is_dir().then_some(dir)
}

/// `rel` inside the shared data folder, or `None` after printing a SKIP line naming `what`
/// needs it (for optional tests and benchmarks).
pub fn path_or_skip(rel: &str, what: &str) -> Option<PathBuf> {
    match root().map(|r| r.join(rel)).filter(|p| p.exists()) {
        Some(p) => Some(p),
        None => {
            eprintln!(
                "SKIP {what}: shared data `{rel}` not found (../shared/data beside the workspace, \
                 or set GANSLAM_SHARED_DATA)"
            );
            None
        }
    }
}
