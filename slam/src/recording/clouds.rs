//! `sensor_msgs/PointCloud2` recordings for the 3-D front end: the clouds of one topic, in time
//! order, as the cloud folders give them.
use std::path::{Path, PathBuf};

use super::{
    Format, POINT_CLOUD2, RecordingError, TopicInfo, TopicList, check_monotonic, decode,
    read_container_of,
};

/// The point clouds of one topic of a recording.
#[derive(Clone, Debug)]
pub struct CloudRecording {
    pub path: PathBuf,
    pub format: Format,
    pub topics: Vec<TopicInfo>,
    pub topic: String,
    /// The clouds' `header.frame_id` (of the first message).
    pub frame_id: String,
    /// (header stamp in s, finite x y z points in the sensor frame), in time order.
    pub clouds: Vec<(f64, Vec<[f32; 3]>)>,
    /// What the reader had to work around (a truncated file), for the user.
    pub warnings: Vec<String>,
}

/// Read the clouds of `topic` (default: the only PointCloud2 topic).
pub fn read_cloud_recording(
    path: &Path,
    topic: Option<&str>,
) -> Result<CloudRecording, RecordingError> {
    let (format, container) = read_container_of(path, &|ty| ty == POINT_CLOUD2)?;
    let cx = TopicList {
        path,
        topics: &container.topics,
    };
    let topic = match topic {
        Some(t) => cx.require(t, POINT_CLOUD2, "--cloud-topic")?,
        None => match cx.of_type(POINT_CLOUD2).as_slice() {
            [one] => one.to_string(),
            [] => return Err(cx.no_topic(POINT_CLOUD2, "")),
            many => return Err(cx.several_topics(POINT_CLOUD2, many, "--cloud-topic")),
        },
    };
    let mut messages: Vec<_> = container
        .messages
        .iter()
        .filter(|m| m.topic == topic)
        .collect();
    messages.sort_by_key(|m| m.log_time_ns);
    let mut frame_id = String::new();
    let mut clouds = Vec::with_capacity(messages.len());
    for (i, m) in messages.iter().enumerate() {
        let mut c = decode::point_cloud2(&m.data, container.wire).map_err(|e| {
            cx.message_error(
                &topic,
                format!(
                    "message {i} (log time {:.6} s): {e}",
                    m.log_time_ns as f64 * 1e-9
                ),
            )
        })?;
        if c.header.stamp == 0.0 {
            c.header.stamp = m.log_time_ns as f64 * 1e-9;
        }
        if i == 0 {
            frame_id = c.header.frame_id.clone();
        }
        clouds.push((c.header.stamp, c.points));
    }
    if clouds.is_empty() {
        return Err(cx.message_error(&topic, "holds no messages: nothing to map".into()));
    }
    check_monotonic(&cx, &topic, clouds.iter().map(|c| c.0))?;
    let warnings = container
        .truncated
        .iter()
        .map(|t| format!("truncated: {t}; mapping what it holds"))
        .collect();
    Ok(CloudRecording {
        path: path.to_path_buf(),
        format,
        topics: container.topics.clone(),
        topic,
        frame_id,
        clouds,
        warnings,
    })
}
