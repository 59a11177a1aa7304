//! ROS 2 bags (rosbag2): a folder with `metadata.yaml` naming its storage (`sqlite3` or `mcap`)
//! and files, or one `.db3` file given directly. A `.db3` holds the tables
//! `topics(id, name, type, serialization_format, …)` and `messages(id, topic_id, timestamp, data)`.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};
use yaml_rust2::{Yaml, YamlLoader};

use super::decode::Wire;
use super::{Container, RawMessage, RecordingError, TopicInfo};

/// The storage and files a `metadata.yaml` names.
pub struct Metadata {
    pub storage: String,
    pub files: Vec<PathBuf>,
}

/// Parse `<dir>/metadata.yaml`.
pub fn read_metadata(dir: &Path) -> Result<Metadata, RecordingError> {
    let path = dir.join("metadata.yaml");
    if !path.is_file() {
        let db3: Vec<String> = std::fs::read_dir(dir)
            .map(|rd| {
                rd.filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.ends_with(".db3") || n.ends_with(".mcap"))
                    .collect()
            })
            .unwrap_or_default();
        let hint = if db3.is_empty() {
            String::new()
        } else {
            format!(" (it holds {}: pass that file itself)", db3.join(", "))
        };
        return Err(RecordingError::Format {
            path: dir.to_path_buf(),
            message: format!("a ROS 2 bag folder needs metadata.yaml, and this one has none{hint}"),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(|source| RecordingError::Io {
        path: path.clone(),
        source,
    })?;
    let bad = |message: String| RecordingError::Format {
        path: path.clone(),
        message,
    };
    let docs = YamlLoader::load_from_str(&text).map_err(|e| bad(format!("not YAML: {e}")))?;
    let info = &docs.first().ok_or_else(|| bad("empty".into()))?["rosbag2_bagfile_information"];
    let storage = info["storage_identifier"]
        .as_str()
        .ok_or_else(|| {
            bad("rosbag2_bagfile_information.storage_identifier: expected a string".into())
        })?
        .to_string();
    let files: Vec<PathBuf> = match &info["relative_file_paths"] {
        Yaml::Array(a) => a
            .iter()
            .map(|f| f.as_str().map(|s| dir.join(s)))
            .collect::<Option<_>>()
            .ok_or_else(|| bad("relative_file_paths: expected a list of file names".into()))?,
        _ => {
            return Err(bad(
                "rosbag2_bagfile_information.relative_file_paths: expected a list".into(),
            ));
        }
    };
    if files.is_empty() {
        return Err(bad("relative_file_paths is empty".into()));
    }
    let compression = info["compression_format"].as_str().unwrap_or("");
    if !compression.is_empty() {
        return Err(bad(format!(
            "compression_format {compression:?}: compressed ROS 2 bags are not read (decompress it with `ros2 bag decompress` or rosbags-convert)"
        )));
    }
    Ok(Metadata { storage, files })
}

/// Whether `head` is an SQLite 3 database.
pub fn is_sqlite(head: &[u8]) -> bool {
    head.starts_with(b"SQLite format 3\0")
}

/// Read one `.db3`: its topics and the messages of the types `wanted` accepts, in row order. A database
/// that breaks part way (a truncated file) yields the rows read before the break.
pub fn read_db3(path: &Path, wanted: &dyn Fn(&str) -> bool) -> Result<Container, RecordingError> {
    let sql = |e: rusqlite::Error| RecordingError::Format {
        path: path.to_path_buf(),
        message: format!("not a readable rosbag2 SQLite database: {e}"),
    };
    let conn = Connection::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(sql)?;
    let mut topics = Vec::new();
    let mut by_id: HashMap<i64, usize> = HashMap::new();
    let mut stmt = conn
        .prepare("SELECT id, name, type, serialization_format FROM topics")
        .map_err(sql)?;
    let rows = stmt
        .query_map([], |r| {
            Ok((
                r.get::<_, i64>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, String>(3)?,
            ))
        })
        .map_err(sql)?;
    for row in rows {
        let (id, name, ty, ser) = row.map_err(sql)?;
        if ser != "cdr" && wanted(&super::normalise_type(&ty)) {
            return Err(RecordingError::Message {
                path: path.to_path_buf(),
                topic: name,
                message: format!("serialization_format {ser:?}, expected \"cdr\""),
            });
        }
        by_id.insert(id, topics.len());
        topics.push(TopicInfo {
            name,
            msg_type: super::normalise_type(&ty),
            count: 0,
        });
    }
    let mut messages = Vec::new();
    let mut truncated = None;
    let mut rows_read = 0usize;
    let mut stmt = conn
        .prepare("SELECT topic_id, timestamp, data FROM messages")
        .map_err(sql)?;
    let mut rows = stmt.query([]).map_err(sql)?;
    loop {
        let row = match rows.next() {
            Ok(Some(r)) => {
                rows_read += 1;
                r
            }
            Ok(None) => break,
            Err(e) => {
                truncated = Some(format!(
                    "the messages table breaks after {rows_read} rows: {e}"
                ));
                break;
            }
        };
        let (Ok(id), Ok(ts)) = (row.get::<_, i64>(0), row.get::<_, i64>(1)) else {
            continue;
        };
        let Some(&k) = by_id.get(&id) else { continue };
        topics[k].count += 1;
        if wanted(&topics[k].msg_type) {
            let data: Vec<u8> = row.get(2).map_err(sql)?;
            messages.push(RawMessage {
                topic: topics[k].name.clone(),
                log_time_ns: ts.max(0) as u64,
                data,
            });
        }
    }
    Ok(Container {
        topics,
        messages,
        wire: Wire::Cdr,
        truncated,
    })
}
