//! The recording's topics: choosing the ones to read, and errors that name them; the stamp
//! order check both readers share.
use std::path::Path;

use super::*;

pub(super) fn check_monotonic(
    cx: &TopicList,
    topic: &str,
    stamps: impl Iterator<Item = f64>,
) -> Result<(), RecordingError> {
    let mut prev = f64::NEG_INFINITY;
    for (i, t) in stamps.enumerate() {
        if t < prev {
            return Err(cx.message_error(topic, format!(
                "message {i} has header stamp {t:.9} s, before the previous one's {prev:.9} s (stamps must not go backwards)"
            )));
        }
        prev = t;
    }
    Ok(())
}

/// The recording's topic list, for choosing topics and naming them in errors.
pub(super) struct TopicList<'a> {
    pub(super) path: &'a Path,
    pub(super) topics: &'a [TopicInfo],
}

impl TopicList<'_> {
    pub(super) fn message_error(&self, topic: &str, message: String) -> RecordingError {
        RecordingError::Message {
            path: self.path.to_path_buf(),
            topic: topic.to_string(),
            message,
        }
    }

    pub(super) fn type_of(&self, topic: &str) -> &str {
        self.topics
            .iter()
            .find(|t| t.name == topic)
            .map_or("", |t| t.msg_type.as_str())
    }

    pub(super) fn of_type(&self, ty: &str) -> Vec<&str> {
        self.topics
            .iter()
            .filter(|t| t.msg_type == ty)
            .map(|t| t.name.as_str())
            .collect()
    }

    pub(super) fn listing(&self) -> String {
        let v: Vec<String> = self
            .topics
            .iter()
            .map(|t| format!("{} ({})", t.name, t.msg_type))
            .collect();
        if v.is_empty() {
            "none".into()
        } else {
            v.join(", ")
        }
    }

    /// A named topic must exist and have type `ty`.
    pub(super) fn require(
        &self,
        topic: &str,
        ty: &str,
        flag: &str,
    ) -> Result<String, RecordingError> {
        match self.topics.iter().find(|t| t.name == topic) {
            None => Err(self.message_error(
                topic,
                format!(
                    "no such topic ({flag}); the recording has {}",
                    self.listing()
                ),
            )),
            Some(t) if t.msg_type != ty => Err(self.message_error(
                topic,
                format!(
                    "message type {}, expected {ty} ({flag}); topics of that type: {}",
                    if t.msg_type.is_empty() {
                        "unknown"
                    } else {
                        t.msg_type.as_str()
                    },
                    self.of_type(ty).join(", ")
                ),
            )),
            Some(t) => Ok(t.name.clone()),
        }
    }

    pub(super) fn scan_topic(&self, opts: &RecordingOptions) -> Result<String, RecordingError> {
        if let Some(t) = &opts.scan_topic {
            return self.require(t, LASER_SCAN, "--scan-topic");
        }
        let scans = self.of_type(LASER_SCAN);
        match scans.as_slice() {
            [one] => Ok(one.to_string()),
            [] => {
                let clouds = self.of_type(POINT_CLOUD2);
                let note = if clouds.is_empty() {
                    String::new()
                } else {
                    format!(
                        " (its {POINT_CLOUD2} topics {} map with --cloud-topic)",
                        clouds.join(", ")
                    )
                };
                Err(self.no_topic(LASER_SCAN, &note))
            }
            many if many.contains(&"/scan") => Ok("/scan".into()),
            many => Err(self.several_topics(LASER_SCAN, many, "--scan-topic")),
        }
    }

    /// No topic of type `ty` (`note` says why that matters, or is empty).
    pub(super) fn no_topic(&self, ty: &str, note: &str) -> RecordingError {
        RecordingError::Format {
            path: self.path.to_path_buf(),
            message: format!(
                "no {ty} topic to map{note}; the recording has {}",
                self.listing()
            ),
        }
    }

    /// Several topics of type `ty` and no `flag` to choose one.
    pub(super) fn several_topics(&self, ty: &str, many: &[&str], flag: &str) -> RecordingError {
        RecordingError::Format {
            path: self.path.to_path_buf(),
            message: format!(
                "several {ty} topics ({}): choose one with {flag}",
                many.join(", ")
            ),
        }
    }

    pub(super) fn odom_topic(
        &self,
        opts: &RecordingOptions,
    ) -> Result<Option<String>, RecordingError> {
        if let Some(t) = &opts.odom_topic {
            return self.require(t, ODOMETRY, "--odom-topic").map(Some);
        }
        if opts.odom_frame.is_some() {
            return Ok(None);
        }
        let odoms = self.of_type(ODOMETRY);
        Ok(if odoms.contains(&"/odom") {
            Some("/odom".into())
        } else if let [one] = odoms.as_slice() {
            Some(one.to_string())
        } else {
            None
        })
    }
}
