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

pub fn read(
    path: &Path,
    bytes: &[u8],
    wanted: &dyn Fn(&str) -> bool,
) -> Result<Container, RecordingError> {
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| RecordingError::Format {
                path: path.to_path_buf(),
                message: format!("not a readable MCAP file: {e}"),
            })?;
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut messages = Vec::new();
    let mut wire = None;
    let mut truncated = None;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                truncated = Some(format!(
                    "the file breaks after {} messages: {e}",
                    messages.len()
                ));
                break;
            }
        };
        let topic = &m.channel.topic;
        let k = *index.entry(topic.clone()).or_insert_with(|| {
            let ty = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
            topics.push(TopicInfo {
                name: topic.clone(),
                msg_type: super::normalise_type(ty),
                count: 0,
            });
            topics.len() - 1
        });
        topics[k].count += 1;
        if !wanted(&topics[k].msg_type) {
            continue;
        }
        let w = wire_of(&m.channel.message_encoding).ok_or_else(|| RecordingError::Message {
            path: path.to_path_buf(),
            topic: topic.clone(),
            message: format!(
                "message encoding {:?}, expected \"cdr\" or \"ros1\"",
                m.channel.message_encoding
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
            log_time_ns: m.log_time,
            data: m.data.into_owned(),
        });
    }
    Ok(Container {
        topics,
        messages,
        wire: wire.unwrap_or(Wire::Cdr),
        truncated,
    })
}
