//! ROS recordings as 2-D mapper input: ROS 1 bags (v2.0), ROS 2 bags (sqlite3 `.db3` with
//! `metadata.yaml`) and MCAP files. [`read_recording`] turns one into the same time-ordered
//! [`LaserScan`] records a CARMEN log gives, each with the laser's odometry pose at its stamp:
//! * scans: `sensor_msgs/LaserScan` (Inf, NaN and readings outside `[range_min, range_max]`
//!   become no-returns, stored as `f32::INFINITY`: neither a hit nor a free ray);
//! * odometry: `nav_msgs/Odometry` or the `/tf` edge odom→base, interpolated at the scan stamp;
//! * the laser's mounting: base→laser frame from `/tf_static` or `/tf`.
//!
//! A `map→odom` transform in the recording (a localiser that ran while recording) is never
//! used: poses are only looked up below the odometry frame.
mod clouds;
pub mod decode;
mod mcap_file;
pub mod mcap_out;
mod ros1;
mod rosbag2;
mod scans;
mod tf;
mod topics;

use std::path::{Path, PathBuf};

use ogm::Pose2;

use crate::LaserScan;
pub use clouds::{CloudRecording, read_cloud_recording};
pub use decode::{Header, LaserScanMsg, OdometryMsg, PointCloudMsg, TransformMsg, Wire};
use scans::recording_from;
pub use tf::{TfBuffer, planar};
use topics::{TopicList, check_monotonic};

pub const LASER_SCAN: &str = "sensor_msgs/LaserScan";
pub const ODOMETRY: &str = "nav_msgs/Odometry";
pub const TF_MESSAGE: &str = "tf2_msgs/TFMessage";
pub const POINT_CLOUD2: &str = "sensor_msgs/PointCloud2";

/// Scans may be this far (s) outside the odometry's time span and still take its end pose.
const ODOM_SLACK_S: f64 = 0.05;

#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The container itself (bag, database, MCAP, metadata.yaml) is unreadable.
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    /// A topic or one of its messages is not what a mapper can use.
    #[error("{path}: topic {topic}: {message}")]
    Message {
        path: PathBuf,
        topic: String,
        message: String,
    },
}

/// One topic of a recording, with its type as `package/Type` (ROS 2's `/msg/` removed).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    pub msg_type: String,
    pub count: usize,
}

/// A serialized message as the container stored it.
#[derive(Clone, Debug)]
pub struct RawMessage {
    pub topic: String,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// What a container reader returns.
pub struct Container {
    pub topics: Vec<TopicInfo>,
    /// Messages of the types asked for, in file order.
    pub messages: Vec<RawMessage>,
    pub wire: Wire,
    /// Why reading stopped early (a cut-off file), if it did.
    pub truncated: Option<String>,
}

/// `sensor_msgs/msg/LaserScan` → `sensor_msgs/LaserScan`.
pub fn normalise_type(ty: &str) -> String {
    ty.replacen("/msg/", "/", 1)
}

/// The kind of recording at a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Ros1Bag,
    /// A rosbag2 folder (with `metadata.yaml`) or one `.db3` file.
    Rosbag2,
    Mcap,
}

/// Topics and frames to use; `None` picks the default (see [`read_recording`]).
#[derive(Clone, Debug, Default)]
pub struct RecordingOptions {
    pub scan_topic: Option<String>,
    pub odom_topic: Option<String>,
    pub odom_frame: Option<String>,
    pub base_frame: Option<String>,
}

/// Where the odometry came from.
#[derive(Clone, Debug, PartialEq)]
pub enum OdometrySource {
    Topic(String),
    Tf,
}

/// A recording read for mapping.
#[derive(Clone, Debug)]
pub struct Recording {
    pub path: PathBuf,
    pub format: Format,
    pub topics: Vec<TopicInfo>,
    pub scan_topic: String,
    pub odometry: OdometrySource,
    pub odom_frame: String,
    pub base_frame: String,
    pub laser_frame: String,
    /// `base_from_laser`, the laser's planar mounting.
    pub base_from_laser: Pose2,
    /// Time-ordered scans; `odom` is `odom_from_laser` at the scan stamp.
    pub scans: Vec<LaserScan>,
    /// Scan messages left out (no odometry at their stamp).
    pub scans_without_odometry: usize,
    /// What the reader had to work around (a truncated file, conflicting frames), for the user.
    pub warnings: Vec<String>,
}

/// What kind of recording `path` is, from its content (a folder: its `metadata.yaml`).
pub fn detect(path: &Path) -> Result<Format, RecordingError> {
    if path.is_dir() {
        let meta = rosbag2::read_metadata(path)?;
        return Ok(if meta.storage == "mcap" {
            Format::Mcap
        } else {
            Format::Rosbag2
        });
    }
    let head = read_head(path)?;
    if ros1::is_ros1_bag(&head) {
        Ok(Format::Ros1Bag)
    } else if mcap_file::is_mcap(&head) {
        Ok(Format::Mcap)
    } else if rosbag2::is_sqlite(&head) {
        Ok(Format::Rosbag2)
    } else {
        Err(RecordingError::Format {
            path: path.to_path_buf(),
            message: "not a recording: expected a ROS 1 bag v2.0, an MCAP file, a rosbag2 .db3 or a rosbag2 folder with metadata.yaml".into(),
        })
    }
}

/// Whether `path` looks like a ROS recording (by content, not by name). A folder holding a
/// `.db3` or `.mcap` file counts, so that a bag folder without `metadata.yaml` is reported as
/// such rather than read as something else.
pub fn is_recording(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file()
            || std::fs::read_dir(path).is_ok_and(|rd| {
                rd.filter_map(|e| e.ok())
                    .any(|e| detect(&e.path()).is_ok_and(|f| f != Format::Ros1Bag))
            });
    }
    detect(path).is_ok()
}

fn read_head(path: &Path) -> Result<Vec<u8>, RecordingError> {
    use std::io::Read;
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut head = Vec::with_capacity(16);
    std::fs::File::open(path)
        .map_err(io)?
        .take(16)
        .read_to_end(&mut head)
        .map_err(io)?;
    Ok(head)
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, RecordingError> {
    std::fs::read(path).map_err(|source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn is_wanted(ty: &str) -> bool {
    matches!(ty, LASER_SCAN | ODOMETRY | TF_MESSAGE)
}

/// Open any supported recording and return its topics and the mapper-relevant messages.
pub fn read_container(path: &Path) -> Result<(Format, Container), RecordingError> {
    read_container_of(path, &is_wanted)
}

/// Open any supported recording and return its topics and the messages whose type `wanted`
/// accepts.
fn read_container_of(
    path: &Path,
    is_wanted: &dyn Fn(&str) -> bool,
) -> Result<(Format, Container), RecordingError> {
    let format = detect(path)?;
    let files = if path.is_dir() {
        rosbag2::read_metadata(path)?.files
    } else {
        vec![path.to_path_buf()]
    };
    let mut merged: Option<Container> = None;
    for file in &files {
        let c = match format {
            Format::Ros1Bag => ros1::read(file, &read_bytes(file)?, is_wanted)?,
            Format::Mcap => mcap_file::read(file, &read_bytes(file)?, is_wanted)?,
            Format::Rosbag2 => rosbag2::read_db3(file, is_wanted)?,
        };
        let truncated = c
            .truncated
            .as_ref()
            .map(|t| format!("{}: {t}", file.display()));
        merged = Some(match merged {
            None => Container { truncated, ..c },
            Some(mut m) => {
                for t in c.topics {
                    match m.topics.iter_mut().find(|x| x.name == t.name) {
                        Some(x) => x.count += t.count,
                        None => m.topics.push(t),
                    }
                }
                m.messages.extend(c.messages);
                m.truncated = m.truncated.or(truncated);
                m
            }
        });
    }
    merged
        .map(|c| (format, c))
        .ok_or_else(|| RecordingError::Format {
            path: path.to_path_buf(),
            message: "the recording names no files".into(),
        })
}

/// Read a recording into mapper scans.
///
/// Defaults: the scan topic is the only `sensor_msgs/LaserScan` topic, or `/scan` among several;
/// odometry is `/odom` (or the only `nav_msgs/Odometry` topic), else the `/tf` edge
/// `odom_frame → base_frame` (`odom`, `base_link`); `--odom-frame` alone selects `/tf`. The base
/// frame defaults to the odometry's `child_frame_id`.
pub fn read_recording(path: &Path, opts: &RecordingOptions) -> Result<Recording, RecordingError> {
    let (format, container) = read_container(path)?;
    recording_from(path, format, container, opts)
}

/// What a recording gives the mapper: laser scans with odometry, or point clouds.
#[derive(Clone, Debug)]
pub enum Mappable {
    Scans(Recording),
    Clouds(CloudRecording),
}

/// Read a recording for `ganslam map`: its point clouds when `cloud_topic` is given or when it
/// has a PointCloud2 topic and no LaserScan one ([`read_cloud_recording`]), else its scans
/// ([`read_recording`]). A scan recording is read once.
pub fn read_mappable(
    path: &Path,
    opts: &RecordingOptions,
    cloud_topic: Option<&str>,
) -> Result<Mappable, RecordingError> {
    if cloud_topic.is_some() {
        return read_cloud_recording(path, cloud_topic).map(Mappable::Clouds);
    }
    let (format, container) = read_container(path)?;
    let has = |ty: &str| container.topics.iter().any(|t| t.msg_type == ty);
    if !has(LASER_SCAN) && has(POINT_CLOUD2) {
        return read_cloud_recording(path, None).map(Mappable::Clouds);
    }
    recording_from(path, format, container, opts).map(Mappable::Scans)
}
