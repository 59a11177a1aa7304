//! ROS 1 bag v2.0, read by one linear pass over its records (`header_len u32 | header |
//! data_len u32 | data`), descending into chunks (none, bz2 or lz4). The index records at the end
//! are not needed, so a truncated bag yields every message before the cut.
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use super::{Container, RawMessage, RecordingError, TopicInfo};

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const OP_MESSAGE: u8 = 0x02;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

/// Whether `head` (the first bytes of a file) is a ROS 1 bag v2.0.
pub fn is_ros1_bag(head: &[u8]) -> bool {
    head.starts_with(MAGIC)
}

/// One record, borrowed from the buffer it was read from.
struct Record<'a> {
    fields: HashMap<&'a str, &'a [u8]>,
    data: &'a [u8],
}

impl Record<'_> {
    fn op(&self) -> Option<u8> {
        self.fields.get("op").and_then(|v| v.first().copied())
    }

    fn u32(&self, name: &str) -> Option<u32> {
        let v = self.fields.get(name)?;
        Some(u32::from_le_bytes(v.get(..4)?.try_into().ok()?))
    }

    fn text(&self, name: &str) -> Option<String> {
        self.fields
            .get(name)
            .map(|v| String::from_utf8_lossy(v).into_owned())
    }
}

/// Splits records off a buffer; `Err` carries why the rest is unreadable.
struct Records<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Records<'a> {
    fn next_record(&mut self) -> Option<Result<Record<'a>, String>> {
        if self.pos >= self.buf.len() {
            return None;
        }
        Some(self.read_record())
    }

    fn block(&mut self, what: &str) -> Result<&'a [u8], String> {
        let at = self.pos;
        let len = self
            .buf
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
            .ok_or_else(|| format!("the {what} length at byte {at} is cut off"))?;
        let start = at + 4;
        let end = start
            .checked_add(len)
            .filter(|&e| e <= self.buf.len())
            .ok_or_else(|| {
                format!(
                    "the {what} at byte {at} claims {len} bytes, only {} are left",
                    self.buf.len() - start
                )
            })?;
        self.pos = end;
        Ok(&self.buf[start..end])
    }

    fn read_record(&mut self) -> Result<Record<'a>, String> {
        let at = self.pos;
        let header = self.block("record header")?;
        let fields = parse_fields(header).map_err(|e| format!("record at byte {at}: {e}"))?;
        let data = self.block("record data")?;
        Ok(Record { fields, data })
    }
}

/// `field_len u32 | name=value` entries.
fn parse_fields(mut b: &[u8]) -> Result<HashMap<&str, &[u8]>, String> {
    let mut fields = HashMap::new();
    while !b.is_empty() {
        let len = b
            .get(..4)
            .map(|l| u32::from_le_bytes([l[0], l[1], l[2], l[3]]) as usize)
            .ok_or("header field length cut off")?;
        let field = b
            .get(4..4 + len)
            .ok_or("header field longer than its header")?;
        let eq = field
            .iter()
            .position(|&c| c == b'=')
            .ok_or("header field without '='")?;
        let name = std::str::from_utf8(&field[..eq]).map_err(|_| "header field name not UTF-8")?;
        fields.insert(name, &field[eq + 1..]);
        b = &b[4 + len..];
    }
    Ok(fields)
}

/// `type=…` etc. of a connection record's data (the same field layout as a header).
fn connection_type(rec: &Record) -> Option<String> {
    let f = parse_fields(rec.data).ok()?;
    f.get("type")
        .map(|v| String::from_utf8_lossy(v).into_owned())
}

fn decompress(rec: &Record) -> Result<Vec<u8>, String> {
    let compression = rec.text("compression").unwrap_or_else(|| "none".into());
    let size = rec.u32("size").ok_or("chunk without its size field")? as usize;
    // A chunk's stated size bounds the output: a bomb stops there.
    let mut out = Vec::with_capacity(size.min(64 << 20));
    let limit = size as u64 + 1;
    let read = match compression.as_str() {
        "none" => return Ok(rec.data.to_vec()),
        "bz2" => bzip2::read::BzDecoder::new(rec.data)
            .take(limit)
            .read_to_end(&mut out),
        "lz4" => lz4::Decoder::new(rec.data).and_then(|d| d.take(limit).read_to_end(&mut out)),
        other => {
            return Err(format!(
                "chunk compression {other:?} (expected none, bz2 or lz4)"
            ));
        }
    };
    read.map_err(|e| format!("{compression} chunk does not decompress: {e}"))?;
    if out.len() != size {
        return Err(format!(
            "{compression} chunk decompresses to {} bytes, its header says {size}",
            out.len()
        ));
    }
    Ok(out)
}

/// What one pass collects.
#[derive(Default)]
struct Pass {
    /// conn id → (topic, type)
    connections: HashMap<u32, (String, String)>,
    counts: HashMap<u32, usize>,
    messages: Vec<RawMessage>,
}

impl Pass {
    fn record(&mut self, rec: &Record, wanted: &dyn Fn(&str) -> bool) {
        match rec.op() {
            Some(OP_CONNECTION) => {
                if let (Some(conn), Some(topic), Some(ty)) =
                    (rec.u32("conn"), rec.text("topic"), connection_type(rec))
                {
                    self.connections.insert(conn, (topic, ty));
                }
            }
            Some(OP_MESSAGE) => {
                let (Some(conn), Some(time)) = (rec.u32("conn"), rec.fields.get("time")) else {
                    return;
                };
                *self.counts.entry(conn).or_default() += 1;
                let Some((topic, ty)) = self.connections.get(&conn) else {
                    return;
                };
                if wanted(&super::normalise_type(ty)) && time.len() >= 8 {
                    let sec = u32::from_le_bytes([time[0], time[1], time[2], time[3]]) as u64;
                    let nsec = u32::from_le_bytes([time[4], time[5], time[6], time[7]]) as u64;
                    self.messages.push(RawMessage {
                        topic: topic.clone(),
                        log_time_ns: sec * 1_000_000_000 + nsec,
                        data: rec.data.to_vec(),
                    });
                }
            }
            _ => {}
        }
    }
}

/// Read a ROS 1 bag: the topics it holds, and the messages whose (normalised) type `wanted` accepts.
pub fn read(
    path: &Path,
    bytes: &[u8],
    wanted: &dyn Fn(&str) -> bool,
) -> Result<Container, RecordingError> {
    let bad = |message: String| RecordingError::Format {
        path: path.to_path_buf(),
        message,
    };
    if !is_ros1_bag(bytes) {
        return Err(bad("not a ROS 1 bag v2.0 (no '#ROSBAG V2.0' line)".into()));
    }
    let mut pass = Pass::default();
    let mut records = Records {
        buf: bytes,
        pos: MAGIC.len(),
    };
    let mut truncated = None;
    while let Some(rec) = records.next_record() {
        let rec = match rec {
            Ok(r) => r,
            Err(e) => {
                truncated = Some(e);
                break;
            }
        };
        if rec.op() != Some(OP_CHUNK) {
            pass.record(&rec, wanted);
            continue;
        }
        let chunk =
            decompress(&rec).map_err(|e| bad(format!("chunk before byte {}: {e}", records.pos)))?;
        let mut inner = Records {
            buf: &chunk,
            pos: 0,
        };
        while let Some(r) = inner.next_record() {
            match r {
                Ok(r) => pass.record(&r, wanted),
                Err(e) => {
                    return Err(bad(format!(
                        "inside the chunk before byte {}: {e}",
                        records.pos
                    )));
                }
            }
        }
    }
    Ok(Container {
        topics: topics(&pass),
        messages: pass.messages,
        wire: super::decode::Wire::Ros1,
        truncated,
    })
}

/// One entry per topic (a topic may have several connections), in a stable order.
fn topics(pass: &Pass) -> Vec<TopicInfo> {
    let mut by_name: HashMap<&str, TopicInfo> = HashMap::new();
    for (conn, (topic, ty)) in &pass.connections {
        let t = by_name.entry(topic).or_insert_with(|| TopicInfo {
            name: topic.clone(),
            msg_type: super::normalise_type(ty),
            count: 0,
        });
        t.count += pass.counts.get(conn).copied().unwrap_or(0);
    }
    let mut v: Vec<TopicInfo> = by_name.into_values().collect();
    v.sort_by(|a, b| a.name.cmp(&b.name));
    v
}
