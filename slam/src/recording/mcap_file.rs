//! MCAP recordings (the rosbag2 default storage since Iron), read with the `mcap` crate in one
//! linear pass; a file cut short yields the messages before the cut.
use std::collections::HashMap;
use std::path::Path;

use super::decode::Wire;
use super::{Container, RawMessage, RecordingError, TopicInfo};

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Whether `head` is an MCAP file.
pub fn is_mcap(head: &[u8]) -> bool {
    head.starts_with(MAGIC)
}

fn wire_of(encoding: &str) -> Option<Wire> {
    match encoding {
        "cdr" => Some(Wire::Cdr),
        "ros1" => Some(Wire::Ros1),
        _ => None,
    }
}

/// A chunk may claim at most this many uncompressed bytes per compressed byte (lz4 cannot pass
/// 255; zstd on real recordings stays far below), and at most [`MAX_CHUNK_BYTES`].
const MAX_CHUNK_RATIO: u64 = 1000;
const MAX_CHUNK_BYTES: u64 = 1 << 31;
/// Any chunk may claim this much, whatever its compressed size.
const SMALL_CHUNK_BYTES: u64 = 1 << 24;
const OP_CHUNK: u8 = 0x06;

/// The most uncompressed bytes `compressed` bytes may claim.
fn max_uncompressed(compressed: u64) -> u64 {
    compressed
        .saturating_mul(MAX_CHUNK_RATIO)
        .clamp(SMALL_CHUNK_BYTES, MAX_CHUNK_BYTES)
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// Why a chunk's header cannot be trusted: the `mcap` reader allocates the uncompressed size a
/// chunk claims before it checks anything (a damaged size aborts the process).
fn chunk_problem(body: &[u8]) -> Option<String> {
    // start time u64, end time u64, uncompressed size u64, crc u32, compression (u32 length +
    // bytes), records (u64 length + bytes).
    let Some(uncompressed) = u64_at(body, 16) else {
        return Some("a chunk header cut short".into());
    };
    let compressed = u32_at(body, 28)
        .and_then(|n| 32usize.checked_add(n as usize))
        .and_then(|at| Some((at, u64_at(body, at)?)))
        .filter(|&(at, n)| n <= (body.len() - (at + 8)) as u64);
    let Some((_, compressed)) = compressed else {
        return Some("a chunk whose records run past it".into());
    };
    let bound = max_uncompressed(compressed);
    (uncompressed > bound).then(|| {
        format!(
            "a chunk claims {uncompressed} bytes from {compressed} compressed (at most {bound})"
        )
    })
}

/// How much of `bytes` the `mcap` reader may see: the top-level records up to the first that
/// claims more bytes than the file holds or is a chunk with an implausible size, and why it
/// stops there.
fn sound_prefix(bytes: &[u8]) -> (usize, Option<String>) {
    let mut at = MAGIC.len();
    while let (Some(&op), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) {
        let body = at + 9;
        let left = (bytes.len() - body) as u64;
        if len > left {
            let why = format!("the record at byte {at} claims {len} bytes, {left} remain");
            return (at, Some(why));
        }
        let end = body + len as usize;
        if op == OP_CHUNK
            && let Some(why) = chunk_problem(&bytes[body..end])
        {
            return (at, Some(format!("{why} at byte {at}")));
        }
        at = end;
    }
    (bytes.len(), None)
}

/// A channel as the messages need it: topic, message encoding, schema name.
struct ChannelInfo {
    topic: String,
    encoding: String,
    schema: String,
}

/// One message or the reason the stream stops.
enum Next {
    Message {
        channel: u16,
        log_time_ns: u64,
        data: Vec<u8>,
    },
    End(Option<String>),
}

/// The records of an MCAP file in order, chunks decompressed, fed from a byte slice. Each
/// record is bounded by `record_length_limit` (the crate's own readers bound nothing inside
/// chunks, where a damaged length allocates whatever it claims).
struct Records<'a> {
    reader: mcap::sans_io::LinearReader,
    rest: &'a [u8],
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
}

impl<'a> Records<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        let limit = max_uncompressed(bytes.len() as u64);
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(limit as usize);
        Records {
            reader: mcap::sans_io::LinearReader::new_with_options(options),
            rest: bytes,
            schemas: HashMap::new(),
            channels: HashMap::new(),
        }
    }

    /// The next message, keeping the schemas and channels met on the way.
    fn next_message(&mut self) -> Next {
        use mcap::records::Record;
        use mcap::sans_io::LinearReadEvent;
        while let Some(event) = self.reader.next_event() {
            let (opcode, data) = match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.rest.len());
                    self.reader.insert(n).copy_from_slice(&self.rest[..n]);
                    self.reader.notify_read(n);
                    self.rest = &self.rest[n..];
                    continue;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => (opcode, data),
                Err(e) => return Next::End(Some(e.to_string())),
            };
            match mcap::parse_record(opcode, data) {
                Ok(Record::Schema { header, .. }) => {
                    self.schemas.insert(header.id, header.name);
                }
                Ok(Record::Channel(c)) => {
                    let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    let info = ChannelInfo {
                        topic: c.topic,
                        encoding: c.message_encoding,
                        schema,
                    };
                    self.channels.insert(c.id, info);
                }
                Ok(Record::Message { header, data }) => {
                    return Next::Message {
                        channel: header.channel_id,
                        log_time_ns: header.log_time,
                        data: data.into_owned(),
                    };
                }
                // The summary after the data section repeats what came before.
                Ok(Record::DataEnd(_)) => return Next::End(None),
                Ok(_) => {}
                Err(e) => return Next::End(Some(e.to_string())),
            }
        }
        Next::End(None)
    }
}

pub fn read(
    path: &Path,
    bytes: &[u8],
    wanted: &dyn Fn(&str) -> bool,
) -> Result<Container, RecordingError> {
    let (sound, damage) = sound_prefix(bytes);
    let mut records = Records::new(&bytes[..sound]);
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut messages = Vec::new();
    let mut wire = None;
    let truncated = loop {
        let (channel, log_time_ns, data) = match records.next_message() {
            Next::Message {
                channel,
                log_time_ns,
                data,
            } => (channel, log_time_ns, data),
            Next::End(why) => break why,
        };
        let Some(ch) = records.channels.get(&channel) else {
            break Some(format!("a message on unknown channel {channel}"));
        };
        let topic = &ch.topic;
        let k = *index.entry(topic.clone()).or_insert_with(|| {
            topics.push(TopicInfo {
                name: topic.clone(),
                msg_type: super::normalise_type(&ch.schema),
                count: 0,
            });
            topics.len() - 1
        });
        topics[k].count += 1;
        if !wanted(&topics[k].msg_type) {
            continue;
        }
        let w = wire_of(&ch.encoding).ok_or_else(|| RecordingError::Message {
            path: path.to_path_buf(),
            topic: topic.clone(),
            message: format!(
                "message encoding {:?}, expected \"cdr\" or \"ros1\"",
                ch.encoding
            ),
        })?;
        if wire.is_some_and(|x| x != w) {
            return Err(RecordingError::Message {
                path: path.to_path_buf(),
                topic: topic.clone(),
                message: "channels mix cdr and ros1 encodings".into(),
            });
        }
        wire = Some(w);
        messages.push(RawMessage {
            topic: topic.clone(),
            log_time_ns,
            data,
        });
    };
    if topics.is_empty()
        && damage.is_none()
        && let Some(why) = &truncated
    {
        return Err(RecordingError::Format {
            path: path.to_path_buf(),
            message: format!("not a readable MCAP file: {why}"),
        });
    }
    // Where the pre-scan stopped the reader, its reason is the one to report.
    let truncated = damage
        .or(truncated)
        .map(|why| format!("the file breaks after {} messages: {why}", messages.len()));
    Ok(Container {
        topics,
        messages,
        wire: wire.unwrap_or(Wire::Cdr),
        truncated,
    })
}
