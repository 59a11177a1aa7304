//! Claiming an `--out` folder so that no command ever destroys what it did not write.
//!
//! Rules (docs/reliability.md):
//! * a missing path is created and marked ours: a [`MARKER`] file naming the kind of run;
//! * an existing empty folder is marked and used;
//! * a folder with our marker of the same kind is ours: the command may resume or replace its
//!   own output there;
//! * anything else (a non-empty folder without our marker, our marker of another kind) is refused
//!   unless `force`; a forced folder is written into but never marked, and nothing in it is
//!   deleted;
//! * a path that is not a directory (a file, a device, a symlink to a non-directory) is always
//!   refused;
//! * a [`LOCK`] file holding our pid guards the folder against a second writer while the
//!   [`OutDir`] lives; a lock whose process is gone is taken over with a message;
//! * in a folder that is ours, temporary files left by a dead process (`write_atomic`'s
//!   `.NAME.tmp.PID.N`) and `NAME.tmp` folders (`replace_dir`'s) are removed on claim.
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The marker file of a folder made by ganslam: `{"kind":"<kind>"}`.
pub const MARKER: &str = ".ganslam-out";
/// The lock file of a folder being written: the writer's pid.
pub const LOCK: &str = ".ganslam-lock";

/// Why an output folder cannot be used. Every variant names the path.
#[derive(Debug, thiserror::Error)]
pub enum OutDirError {
    #[error("{}: exists and is not a folder (a file, a device or a link to one); refusing to write there", path.display())]
    NotADirectory { path: PathBuf },
    #[error("{}: a non-empty folder that ganslam did not make (no {MARKER}); pass --force to write into it (nothing of its own is deleted) or choose another --out", path.display())]
    Foreign { path: PathBuf },
    #[error("{}: holds the output of `{found}`, not `{kind}`; pass --force to write into it anyway or choose another --out", path.display())]
    OtherKind {
        path: PathBuf,
        found: String,
        kind: String,
    },
    #[error("{}: being written by process {pid} (lock file {}); wait for it to finish or choose another --out", path.display(), lock.display())]
    Locked {
        path: PathBuf,
        pid: u32,
        lock: PathBuf,
    },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> OutDirError + '_ {
    move |source| OutDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// How the folder came to be ours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// The path did not exist; it was created.
    Created,
    /// An empty folder, now marked.
    Empty,
    /// Our own output of the same kind: resume or replace it.
    Ours,
    /// Someone else's folder, written into because of `--force`; nothing in it is deleted.
    Forced,
}

/// A claimed output folder; the lock is released when it is dropped.
#[derive(Debug)]
pub struct OutDir {
    path: PathBuf,
    claim: Claim,
    lock: PathBuf,
    /// Messages for the user (a stale lock taken over, leftovers removed).
    pub notes: Vec<String>,
}

impl OutDir {
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        self.path.join(p)
    }

    pub fn claim(&self) -> Claim {
        self.claim
    }

    /// Whether everything in the folder is ours to replace or delete (not a forced folder).
    pub fn is_ours(&self) -> bool {
        self.claim != Claim::Forced
    }

    /// Whether the folder held our output of this kind before (a resume or a re-run).
    pub fn existed(&self) -> bool {
        matches!(self.claim, Claim::Ours | Claim::Forced)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        // Only our own lock: a lock taken over by someone else is theirs.
        if read_lock_pid(&self.lock) == Some(std::process::id()) {
            let _ = std::fs::remove_file(&self.lock);
        }
    }
}

/// Claim `path` as the output folder of a `kind` run (e.g. `"simulate-3d"`); see the module doc.
pub fn claim_out_dir(path: &Path, kind: &str, force: bool) -> Result<OutDir, OutDirError> {
    let claim = classify(path, kind, force)?;
    if claim == Claim::Created {
        std::fs::create_dir_all(path).map_err(io_at(path))?;
    }
    let lock = path.join(LOCK);
    let mut notes = Vec::new();
    take_lock(path, &lock, &mut notes)?;
    let mut out = OutDir {
        path: path.to_path_buf(),
        claim,
        lock,
        notes,
    };
    if matches!(claim, Claim::Created | Claim::Empty) {
        let marker = format!("{{\"kind\":\"{kind}\"}}\n");
        super::write_atomic(path.join(MARKER), marker.as_bytes())
            .map_err(io_at(&path.join(MARKER)))?;
    }
    if claim == Claim::Ours {
        let removed = remove_leftovers(path)?;
        if removed > 0 {
            out.notes.push(format!(
                "{}: removed {removed} temporary file(s) left by an interrupted run",
                path.display()
            ));
        }
    }
    Ok(out)
}

/// The kind named by the marker of `dir`, if it has one (`Some("")` for an unreadable marker).
pub fn marker_kind(dir: &Path) -> Option<String> {
    let text = std::fs::read_to_string(dir.join(MARKER)).ok()?;
    let t: String = text.chars().filter(|c| !c.is_whitespace()).collect();
    Some(
        t.strip_prefix("{\"kind\":\"")
            .and_then(|r| r.strip_suffix("\"}"))
            .unwrap_or("")
            .to_string(),
    )
}

fn classify(path: &Path, kind: &str, force: bool) -> Result<Claim, OutDirError> {
    let not_dir = || OutDirError::NotADirectory {
        path: path.to_path_buf(),
    };
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Claim::Created),
        Err(e) => return Err(io_at(path)(e)),
        Ok(_) => {}
    }
    // Follows a link: a link to a folder is that folder; a dangling link is refused.
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => {}
        _ => return Err(not_dir()),
    }
    if let Some(found) = marker_kind(path) {
        return if found == kind {
            Ok(Claim::Ours)
        } else if force {
            Ok(Claim::Forced)
        } else {
            Err(OutDirError::OtherKind {
                path: path.to_path_buf(),
                found: if found.is_empty() {
                    "an unknown command".into()
                } else {
                    found
                },
                kind: kind.into(),
            })
        };
    }
    // A lock alone (a writer killed before it wrote the marker) still counts as empty.
    let mut entries = std::fs::read_dir(path)
        .map_err(io_at(path))?
        .filter(|e| !e.as_ref().is_ok_and(|e| e.file_name() == LOCK));
    if entries.next().is_none() {
        Ok(Claim::Empty)
    } else if force {
        Ok(Claim::Forced)
    } else {
        Err(OutDirError::Foreign {
            path: path.to_path_buf(),
        })
    }
}

/// Create the lock with our pid (`create_new`), taking over one whose process is gone.
fn take_lock(dir: &Path, lock: &Path, notes: &mut Vec<String>) -> Result<(), OutDirError> {
    // Two tries: the second after removing a stale lock (a racing taker makes it fail cleanly).
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(lock)
        {
            Ok(mut f) => {
                write!(f, "{}", std::process::id()).map_err(io_at(lock))?;
                return Ok(());
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(io_at(lock)(e)),
        }
        match read_lock_pid(lock) {
            Some(pid) if pid_alive(pid) => {
                return Err(OutDirError::Locked {
                    path: dir.to_path_buf(),
                    pid,
                    lock: lock.to_path_buf(),
                });
            }
            None if recently_modified(lock) => {
                // Being created right now by another writer (pid not written yet).
                return Err(OutDirError::Locked {
                    path: dir.to_path_buf(),
                    pid: 0,
                    lock: lock.to_path_buf(),
                });
            }
            pid => {
                notes.push(format!(
                    "{}: taking over the lock of process {} (no longer running)",
                    dir.display(),
                    pid.map_or("?".to_string(), |p| p.to_string())
                ));
                match std::fs::remove_file(lock) {
                    Ok(()) => {}
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(io_at(lock)(e)),
                }
            }
        }
    }
    Err(OutDirError::Locked {
        path: dir.to_path_buf(),
        pid: read_lock_pid(lock).unwrap_or(0),
        lock: lock.to_path_buf(),
    })
}

fn read_lock_pid(lock: &Path) -> Option<u32> {
    std::fs::read_to_string(lock).ok()?.trim().parse().ok()
}

fn recently_modified(p: &Path) -> bool {
    std::fs::metadata(p)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.elapsed().ok())
        .is_some_and(|age| age.as_secs() < 5)
}

/// Whether process `pid` is running. Where `/proc` is missing every pid counts as alive, so a
/// lock is never taken from a live writer (a stale one then needs removing by hand).
pub fn pid_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new("/proc").join(pid.to_string()).exists()
}

/// The pid in a `write_atomic` temporary name `.NAME.tmp.PID.N`, if `name` is one.
pub fn temp_file_pid(name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?;
    let (_, tail) = rest.rsplit_once(".tmp.")?;
    let (pid, n) = tail.split_once('.')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Remove, below `dir`, temporary files of dead processes and `NAME.tmp` folders (we hold the
/// lock, so no writer of ours is building one). Returns how many were removed.
fn remove_leftovers(dir: &Path) -> Result<usize, OutDirError> {
    let mut removed = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(io_at(&d))? {
            let entry = entry.map_err(io_at(&d))?;
            let p = entry.path();
            let name = entry.file_name().to_string_lossy().into_owned();
            let ty = entry.file_type().map_err(io_at(&p))?;
            if ty.is_dir() {
                if name.ends_with(".tmp") {
                    std::fs::remove_dir_all(&p).map_err(io_at(&p))?;
                    removed += 1;
                } else {
                    stack.push(p);
                }
            } else if ty.is_file() && temp_file_pid(&name).is_some_and(|pid| !pid_alive(pid)) {
                std::fs::remove_file(&p).map_err(io_at(&p))?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dead_pid() -> u32 {
        let mut c = std::process::Command::new("true").spawn().unwrap();
        let pid = c.id();
        c.wait().unwrap();
        pid
    }

    #[test]
    fn missing_and_empty_folders_are_created_marked_and_locked() {
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("a/b");
        let out = claim_out_dir(&p, "render", false).unwrap();
        assert_eq!(out.claim(), Claim::Created);
        assert_eq!(marker_kind(&p).as_deref(), Some("render"));
        assert_eq!(read_lock_pid(&p.join(LOCK)), Some(std::process::id()));
        drop(out);
        assert!(!p.join(LOCK).exists(), "lock released on drop");
        let e = t.path().join("empty");
        std::fs::create_dir(&e).unwrap();
        assert_eq!(
            claim_out_dir(&e, "map", false).unwrap().claim(),
            Claim::Empty
        );
        assert_eq!(marker_kind(&e).as_deref(), Some("map"));
    }

    #[test]
    fn own_folder_of_the_same_kind_is_ours_and_another_kind_is_refused() {
        let t = tempfile::tempdir().unwrap();
        drop(claim_out_dir(t.path(), "generate", false).unwrap());
        std::fs::write(t.path().join("x.png"), b"x").unwrap();
        let again = claim_out_dir(t.path(), "generate", false).unwrap();
        assert_eq!(again.claim(), Claim::Ours);
        drop(again);
        let e = claim_out_dir(t.path(), "train", false).unwrap_err();
        assert!(matches!(e, OutDirError::OtherKind { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        let f = claim_out_dir(t.path(), "train", true).unwrap();
        assert_eq!(f.claim(), Claim::Forced);
        drop(f);
        assert_eq!(marker_kind(t.path()).as_deref(), Some("generate"));
    }

    #[test]
    fn a_foreign_folder_is_refused_without_force_and_kept_with_it() {
        let t = tempfile::tempdir().unwrap();
        std::fs::write(t.path().join("thesis.tex"), b"precious").unwrap();
        // A temp-looking file of a dead pid in a foreign folder is not ours to delete.
        let tmpish = format!(".a.tmp.{}.0", dead_pid());
        std::fs::write(t.path().join(&tmpish), b"?").unwrap();
        let e = claim_out_dir(t.path(), "simulate-3d", false).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(&t.path().display().to_string()), "{msg}");
        assert!(msg.contains("--force"), "{msg}");
        let f = claim_out_dir(t.path(), "simulate-3d", true).unwrap();
        assert!(!f.is_ours());
        drop(f);
        assert_eq!(
            std::fs::read(t.path().join("thesis.tex")).unwrap(),
            b"precious"
        );
        assert!(t.path().join(&tmpish).exists());
        assert!(
            !t.path().join(MARKER).exists(),
            "a forced folder is not marked"
        );
    }

    #[test]
    fn non_directories_are_always_refused() {
        let t = tempfile::tempdir().unwrap();
        let file = t.path().join("f");
        std::fs::write(&file, b"keep").unwrap();
        for force in [false, true] {
            let e = claim_out_dir(&file, "x", force).unwrap_err();
            assert!(matches!(e, OutDirError::NotADirectory { .. }), "{e}");
        }
        assert_eq!(std::fs::read(&file).unwrap(), b"keep");
        assert!(!t.path().join("f.old").exists());
        let dev = Path::new("/dev/null");
        assert!(matches!(
            claim_out_dir(dev, "x", true),
            Err(OutDirError::NotADirectory { .. })
        ));
        #[cfg(unix)]
        {
            let link = t.path().join("link");
            std::os::unix::fs::symlink(&file, &link).unwrap();
            assert!(matches!(
                claim_out_dir(&link, "x", true),
                Err(OutDirError::NotADirectory { .. })
            ));
            let dangling = t.path().join("dangling");
            std::os::unix::fs::symlink(t.path().join("nowhere"), &dangling).unwrap();
            assert!(matches!(
                claim_out_dir(&dangling, "x", true),
                Err(OutDirError::NotADirectory { .. })
            ));
        }
    }

    #[test]
    fn a_live_lock_refuses_a_second_writer_and_a_stale_one_is_taken_over() {
        let t = tempfile::tempdir().unwrap();
        let first = claim_out_dir(t.path(), "generate", false).unwrap();
        let e = claim_out_dir(t.path(), "generate", false).unwrap_err();
        assert!(
            matches!(e, OutDirError::Locked { pid, .. } if pid == std::process::id()),
            "{e}"
        );
        drop(first);
        let dead = dead_pid();
        std::fs::write(t.path().join(LOCK), dead.to_string()).unwrap();
        let out = claim_out_dir(t.path(), "generate", false).unwrap();
        assert!(
            out.notes.iter().any(|n| n.contains(&dead.to_string())),
            "{:?}",
            out.notes
        );
        assert_eq!(
            read_lock_pid(&t.path().join(LOCK)),
            Some(std::process::id())
        );
    }

    #[test]
    fn leftovers_of_dead_writers_are_removed_from_our_folder_only() {
        let t = tempfile::tempdir().unwrap();
        drop(claim_out_dir(t.path(), "render", false).unwrap());
        let dead = dead_pid();
        let sub = t.path().join("trainA");
        std::fs::create_dir(&sub).unwrap();
        let stale = sub.join(format!(".a.png.tmp.{dead}.3"));
        let live = t
            .path()
            .join(format!(".b.png.tmp.{}.0", std::process::id()));
        let keep = t.path().join("a.png");
        for p in [&stale, &live, &keep] {
            std::fs::write(p, b"x").unwrap();
        }
        std::fs::create_dir_all(t.path().join("checkpoint.tmp/inner")).unwrap();
        let out = claim_out_dir(t.path(), "render", false).unwrap();
        assert!(!stale.exists());
        assert!(live.exists(), "a live writer's temp file stays");
        assert!(keep.exists());
        assert!(!t.path().join("checkpoint.tmp").exists());
        assert_eq!(out.notes.len(), 1, "{:?}", out.notes);
    }

    #[test]
    fn temp_names_parse() {
        assert_eq!(temp_file_pid(".a.yaml.tmp.123.7"), Some(123));
        assert_eq!(temp_file_pid(".a.tmp.1.x"), None);
        assert_eq!(temp_file_pid("a.tmp.1.2"), None);
    }
}
