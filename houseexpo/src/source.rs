//! Where plans come from: one JSON file, a folder of `*.json` (sorted by name), or a
//! `json.tar.gz` read as a stream (never extracted). Iteration yields one `Result` per plan so a
//! bad plan never stops the others; an unreadable archive ends the stream with one error.

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread;

use crate::{Plan, PlanError};

/// A plan's bytes and where they came from, not yet parsed: lets callers parse and validate in
/// parallel while one thread decompresses.
#[derive(Clone, Debug)]
pub struct RawPlan {
    /// File stem (`<id>` of `json/<id>.json`).
    pub name: String,
    /// Where it came from, for messages: a path, or `archive.tar.gz:json/<id>.json`.
    pub origin: String,
    pub bytes: Vec<u8>,
}

impl RawPlan {
    /// Parse and validate.
    pub fn parse(&self) -> Result<Plan, PlanError> {
        Plan::from_json_slice(&self.bytes, &self.origin)
    }
}

#[derive(Clone, Debug)]
enum Kind {
    File(PathBuf),
    Dir(Vec<PathBuf>),
    TarGz(PathBuf),
}

/// A set of plans to stream, optionally restricted to a set of ids.
#[derive(Clone, Debug)]
pub struct PlanSource {
    path: PathBuf,
    kind: Kind,
    ids: Option<HashSet<String>>,
}

fn is_targz(p: &Path) -> bool {
    let s = p.to_string_lossy();
    s.ends_with(".tar.gz") || s.ends_with(".tgz")
}

fn io_err(path: &Path, source: std::io::Error) -> PlanError {
    PlanError::Io {
        file: path.display().to_string(),
        source,
    }
}

fn json_files(dir: &Path) -> Result<Vec<PathBuf>, PlanError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| io_err(dir, e))? {
        let p = entry.map_err(|e| io_err(dir, e))?.path();
        if p.is_file() && p.extension().is_some_and(|e| e == "json") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

impl PlanSource {
    /// A `.json` file, a folder holding `*.json` (or a `json/` subfolder of them, the layout of
    /// an extracted archive), or a `.tar.gz`/`.tgz` archive.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, PlanError> {
        let path = path.as_ref().to_path_buf();
        let meta = std::fs::metadata(&path).map_err(|e| io_err(&path, e))?;
        let kind = if meta.is_dir() {
            let mut files = json_files(&path)?;
            if files.is_empty() && path.join("json").is_dir() {
                files = json_files(&path.join("json"))?;
            }
            if files.is_empty() {
                return Err(PlanError::Io {
                    file: path.display().to_string(),
                    source: std::io::Error::new(
                        std::io::ErrorKind::NotFound,
                        "no *.json plans in this folder (nor in its json/ subfolder)",
                    ),
                });
            }
            Kind::Dir(files)
        } else if is_targz(&path) {
            Kind::TarGz(path.clone())
        } else {
            Kind::File(path.clone())
        };
        Ok(PlanSource {
            path,
            kind,
            ids: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Keep only plans whose name (file stem) is in `ids`.
    pub fn with_ids(mut self, ids: HashSet<String>) -> Self {
        self.ids = Some(ids);
        self
    }

    /// Keep only the plans of a split, using the lists found by [`SplitLists::find`].
    pub fn with_split(self, split: Split) -> Result<Self, PlanError> {
        match split {
            Split::All => Ok(self),
            _ => {
                let lists = SplitLists::find(&self.path)?;
                let ids = lists.ids(split).iter().cloned().collect();
                Ok(self.with_ids(ids))
            }
        }
    }

    /// Number of plans, when known without reading an archive.
    pub fn len_hint(&self) -> Option<usize> {
        let keep = |p: &PathBuf| self.keeps(&stem(p));
        match &self.kind {
            Kind::File(p) => Some(usize::from(keep(p))),
            Kind::Dir(v) => Some(v.iter().filter(|p| keep(p)).count()),
            Kind::TarGz(_) => self.ids.as_ref().map(|s| s.len()),
        }
    }

    fn keeps(&self, name: &str) -> bool {
        self.ids.as_ref().is_none_or(|s| s.contains(name))
    }

    /// Stream raw plans (bytes + name). Archives are decompressed on a background thread, a
    /// bounded channel ahead of the consumer.
    pub fn iter_raw(&self) -> Box<dyn Iterator<Item = Result<RawPlan, PlanError>> + Send> {
        let files: Vec<PathBuf> = match &self.kind {
            Kind::File(p) => vec![p.clone()],
            Kind::Dir(v) => v.clone(),
            Kind::TarGz(p) => return Box::new(tar_stream(p.clone(), self.ids.clone())),
        };
        let ids = self.ids.clone();
        Box::new(
            files
                .into_iter()
                .filter(move |p| ids.as_ref().is_none_or(|s| s.contains(&stem(p))))
                .map(|p| {
                    let bytes = std::fs::read(&p).map_err(|e| io_err(&p, e))?;
                    Ok(RawPlan {
                        name: stem(&p),
                        origin: p.display().to_string(),
                        bytes,
                    })
                }),
        )
    }

    /// Stream parsed and validated plans as `(name, plan)`.
    pub fn iter(&self) -> impl Iterator<Item = Result<(String, Plan), PlanError>> + Send {
        self.iter_raw()
            .map(|r| r.and_then(|raw| raw.parse().map(|p| (raw.name, p))))
    }
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Read the archive on its own thread and hand members over through a bounded channel; the
/// channel closing (consumer dropped) stops the reader.
fn tar_stream(
    path: PathBuf,
    ids: Option<HashSet<String>>,
) -> impl Iterator<Item = Result<RawPlan, PlanError>> + Send {
    let (tx, rx) = mpsc::sync_channel::<Result<RawPlan, PlanError>>(256);
    thread::spawn(move || {
        if let Err(e) = read_tar(&path, ids.as_ref(), &tx) {
            let _ = tx.send(Err(e));
        }
    });
    rx.into_iter()
}

fn read_tar(
    path: &Path,
    ids: Option<&HashSet<String>>,
    tx: &mpsc::SyncSender<Result<RawPlan, PlanError>>,
) -> Result<(), PlanError> {
    let archive_name = path.display().to_string();
    let file = File::open(path).map_err(|e| io_err(path, e))?;
    let gz = flate2::read::GzDecoder::new(BufReader::with_capacity(1 << 20, file));
    let mut archive = tar::Archive::new(gz);
    let mut last = String::from("before the first member");
    let fail = |member: &str, what: &str, e: std::io::Error| PlanError::Archive {
        archive: archive_name.clone(),
        member: member.to_string(),
        msg: format!("{what}: {e}; expected an intact gzip-compressed tar archive"),
    };
    let entries = archive
        .entries()
        .map_err(|e| fail(&last, "cannot read", e))?;
    for entry in entries {
        let mut entry = entry
            .map_err(|e| fail(&format!("after member `{last}`"), "corrupt or truncated", e))?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let member = entry
            .path()
            .map_err(|e| fail(&format!("after member `{last}`"), "bad member name", e))?
            .to_string_lossy()
            .into_owned();
        last = member.clone();
        let mpath = Path::new(&member);
        if mpath.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let name = stem(mpath);
        if ids.is_some_and(|s| !s.contains(&name)) {
            continue; // the tar reader skips the member's data
        }
        let mut bytes = Vec::with_capacity(entry.size() as usize);
        entry
            .read_to_end(&mut bytes)
            .map_err(|e| fail(&format!("member `{member}`"), "corrupt or truncated", e))?;
        let raw = RawPlan {
            name,
            origin: format!("{archive_name}:{member}"),
            bytes,
        };
        if tx.send(Ok(raw)).is_err() {
            return Ok(()); // consumer gone
        }
    }
    Ok(())
}

/// Which plans of the official HouseExpo split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    Train,
    Test,
    All,
}

impl std::str::FromStr for Split {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "train" => Ok(Split::Train),
            "test" => Ok(Split::Test),
            "all" => Ok(Split::All),
            _ => Err(format!("split `{s}`; expected train, test or all")),
        }
    }
}

/// The train and test id lists (official order kept).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SplitLists {
    pub train: Vec<String>,
    pub test: Vec<String>,
}

/// File names tried, in order, inside each candidate `splits/` folder.
const SPLIT_NAMES: [(&str, &str); 2] = [
    ("train.txt", "test.txt"),
    ("map_id_train.txt", "map_id_test.txt"),
];

impl SplitLists {
    /// Find split lists for a plan source: `splits/` next to the archive or file, inside the
    /// folder, or next to the folder; `train.txt`/`test.txt` (the archive's lists) or the
    /// official `map_id_train.txt`/`map_id_test.txt`.
    pub fn find(source: &Path) -> Result<Self, PlanError> {
        let mut dirs = Vec::new();
        if source.is_dir() {
            dirs.push(source.join("splits"));
        }
        if let Some(parent) = source.parent() {
            let parent = if parent.as_os_str().is_empty() {
                Path::new(".")
            } else {
                parent
            };
            dirs.push(parent.join("splits"));
        }
        let mut tried = Vec::new();
        for d in &dirs {
            for (tr, te) in SPLIT_NAMES {
                let (a, b) = (d.join(tr), d.join(te));
                if a.is_file() && b.is_file() {
                    return Self::load(&a, &b);
                }
                tried.push(a.display().to_string());
            }
        }
        Err(PlanError::Split {
            file: source.display().to_string(),
            msg: format!(
                "no split lists found; looked for {} (and the matching test list)",
                tried.join(", ")
            ),
        })
    }

    /// Read two id lists (one id per line; blank lines and `#` comments ignored).
    pub fn load(train: &Path, test: &Path) -> Result<Self, PlanError> {
        Ok(SplitLists {
            train: read_ids(train)?,
            test: read_ids(test)?,
        })
    }

    pub fn ids(&self, split: Split) -> Vec<String> {
        match split {
            Split::Train => self.train.clone(),
            Split::Test => self.test.clone(),
            Split::All => self.train.iter().chain(&self.test).cloned().collect(),
        }
    }
}

fn read_ids(path: &Path) -> Result<Vec<String>, PlanError> {
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let id = line.trim();
        if id.is_empty() || id.starts_with('#') {
            continue;
        }
        if id.contains(char::is_whitespace) || id.contains('/') {
            return Err(PlanError::Split {
                file: path.display().to_string(),
                msg: format!("line {}: {id:?}; expected one plan id per line", i + 1),
            });
        }
        out.push(id.to_string());
    }
    Ok(out)
}
