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
mod tf;

use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use ogm::Pose2;

use crate::LaserScan;
pub use clouds::{CloudRecording, read_cloud_recording};
pub use decode::{Header, LaserScanMsg, OdometryMsg, PointCloudMsg, TransformMsg, Wire};
pub use tf::{TfBuffer, planar};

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

/// [`read_recording`] on a container already read.
fn recording_from(
    path: &Path,
    format: Format,
    container: Container,
    opts: &RecordingOptions,
) -> Result<Recording, RecordingError> {
    let cx = Context {
        path,
        topics: &container.topics,
    };
    let scan_topic = cx.scan_topic(opts)?;
    let odom_topic = cx.odom_topic(opts)?;
    let mut warnings: Vec<String> = container
        .truncated
        .iter()
        .map(|t| format!("truncated: {t}; mapping what it holds"))
        .collect();
    let wire = container.wire;

    let mut scans_raw = Vec::new();
    let mut odom_msgs = Vec::new();
    let mut tf = TfBuffer::default();
    let mut messages = container.messages;
    messages.sort_by_key(|m| m.log_time_ns);
    for (i, m) in messages.iter().enumerate() {
        let ty = cx.type_of(&m.topic);
        let bad = |e: String| {
            cx.message_error(
                &m.topic,
                format!(
                    "message {i} (log time {:.6} s): {e}",
                    m.log_time_ns as f64 * 1e-9
                ),
            )
        };
        if m.topic == scan_topic {
            let mut s = decode::laser_scan(&m.data, wire).map_err(bad)?;
            if s.header.stamp == 0.0 {
                s.header.stamp = m.log_time_ns as f64 * 1e-9;
            }
            scans_raw.push(s);
        } else if Some(&m.topic) == odom_topic.as_ref() {
            odom_msgs.push(decode::odometry(&m.data, wire).map_err(bad)?);
        } else if ty == TF_MESSAGE {
            let fixed = m.topic.ends_with("tf_static");
            for t in decode::tf_message(&m.data, wire).map_err(bad)? {
                tf.add(
                    &t.header.frame_id,
                    &t.child_frame_id,
                    t.header.stamp,
                    t.transform,
                    fixed,
                );
            }
        }
    }
    tf.sort();
    if !tf.conflicts.is_empty() {
        warnings.push(format!(
            "frames with two parents (the later ignored): {}",
            tf.conflicts.join(", ")
        ));
    }
    check_monotonic(&cx, &scan_topic, scans_raw.iter().map(|s| s.header.stamp))?;

    let (odometry, odom_frame, base_frame, track) = match &odom_topic {
        Some(topic) => {
            check_monotonic(&cx, topic, odom_msgs.iter().map(|o| o.header.stamp))?;
            let first = odom_msgs
                .first()
                .ok_or_else(|| cx.message_error(topic, "holds no messages: no odometry".into()))?;
            let child = tf::frame(&first.child_frame_id).to_string();
            if let Some(b) = &opts.base_frame
                && tf::frame(b) != child
            {
                return Err(cx.message_error(
                    topic,
                    format!("its child_frame_id is {child:?}, not the --base-frame {b:?}"),
                ));
            }
            let track: tf::Series = odom_msgs.iter().map(|o| (o.header.stamp, o.pose)).collect();
            (
                OdometrySource::Topic(topic.clone()),
                tf::frame(&first.header.frame_id).to_string(),
                child,
                track,
            )
        }
        None => {
            let odom = opts
                .odom_frame
                .as_deref()
                .map_or("odom", tf::frame)
                .to_string();
            let base = opts
                .base_frame
                .as_deref()
                .map_or("base_link", tf::frame)
                .to_string();
            let track = tf.series(&odom, &base).cloned().ok_or_else(|| cx.message_error("/tf", format!(
                "no odometry: no nav_msgs/Odometry topic, and no transform {odom} → {base} (choose with --odom-topic, or --odom-frame and --base-frame)"
            )))?;
            check_monotonic(
                &cx,
                &format!("/tf ({odom} → {base})"),
                track.iter().map(|s| s.0),
            )?;
            (OdometrySource::Tf, odom, base, track)
        }
    };

    let Some(first_scan) = scans_raw.first() else {
        return Err(cx.message_error(&scan_topic, "holds no messages".into()));
    };
    let laser_frame = tf::frame(&first_scan.header.frame_id).to_string();
    let mount = tf.lookup(&base_frame, &laser_frame, first_scan.header.stamp).ok_or_else(|| cx.message_error(&scan_topic, format!(
        "no transform from {base_frame} to the scans' frame {laser_frame:?} in /tf_static or /tf (the laser's mounting)"
    )))?;
    let mut scans = Vec::with_capacity(scans_raw.len());
    let mut without_odom = 0;
    for (i, s) in scans_raw.iter().enumerate() {
        let Some(odom_from_base) = tf::interpolate(&track, s.header.stamp, ODOM_SLACK_S) else {
            without_odom += 1;
            continue;
        };
        let scan = to_scan(s, &(odom_from_base * mount))
            .map_err(|e| cx.message_error(&scan_topic, format!("message {i}: {e}")))?;
        scans.push(scan);
    }
    if scans.is_empty() {
        return Err(cx.message_error(
            &scan_topic,
            format!(
                "none of its {} scans lies within the odometry's time span ({:.3} – {:.3} s)",
                scans_raw.len(),
                track.first().map_or(0.0, |t| t.0),
                track.last().map_or(0.0, |t| t.0)
            ),
        ));
    }
    Ok(Recording {
        path: path.to_path_buf(),
        format,
        topics: container.topics,
        scan_topic,
        odometry,
        odom_frame,
        base_frame,
        laser_frame,
        base_from_laser: planar(&mount).0,
        scans,
        scans_without_odometry: without_odom,
        warnings,
    })
}

/// A decoded scan as a mapper record at pose `odom_from_laser`.
fn to_scan(s: &LaserScanMsg, odom_from_laser: &Isometry3<f64>) -> Result<LaserScan, String> {
    let inc = s.angle_increment as f64;
    if !(inc.is_finite() && inc != 0.0 && s.angle_min.is_finite()) {
        return Err(format!(
            "angle_min {} / angle_increment {}: expected finite numbers, a non-zero increment",
            s.angle_min, s.angle_increment
        ));
    }
    if s.ranges.len() < 2 {
        return Err(format!("{} ranges, expected at least 2", s.ranges.len()));
    }
    let (lo, hi) = (s.range_min, s.range_max);
    let ranges = s
        .ranges
        .iter()
        .map(|&r| {
            if r.is_finite() && r >= lo && r <= hi && r > 0.0 {
                r
            } else {
                f32::INFINITY
            }
        })
        .collect();
    let (pose, mirrored) = planar(odom_from_laser);
    let sign = if mirrored { -1.0 } else { 1.0 };
    Ok(LaserScan {
        ranges,
        angle_min: sign * s.angle_min as f64,
        angle_increment: sign * inc,
        range_max: if hi.is_finite() && hi > 0.0 {
            hi as f64 + 1e-3
        } else {
            f64::INFINITY
        },
        timestamp: s.header.stamp,
        odom: pose,
    })
}

fn check_monotonic(
    cx: &Context,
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
struct Context<'a> {
    path: &'a Path,
    topics: &'a [TopicInfo],
}

impl Context<'_> {
    fn message_error(&self, topic: &str, message: String) -> RecordingError {
        RecordingError::Message {
            path: self.path.to_path_buf(),
            topic: topic.to_string(),
            message,
        }
    }

    fn type_of(&self, topic: &str) -> &str {
        self.topics
            .iter()
            .find(|t| t.name == topic)
            .map_or("", |t| t.msg_type.as_str())
    }

    fn of_type(&self, ty: &str) -> Vec<&str> {
        self.topics
            .iter()
            .filter(|t| t.msg_type == ty)
            .map(|t| t.name.as_str())
            .collect()
    }

    fn listing(&self) -> String {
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
    fn require(&self, topic: &str, ty: &str, flag: &str) -> Result<String, RecordingError> {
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

    fn scan_topic(&self, opts: &RecordingOptions) -> Result<String, RecordingError> {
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
    fn no_topic(&self, ty: &str, note: &str) -> RecordingError {
        RecordingError::Format {
            path: self.path.to_path_buf(),
            message: format!(
                "no {ty} topic to map{note}; the recording has {}",
                self.listing()
            ),
        }
    }

    /// Several topics of type `ty` and no `flag` to choose one.
    fn several_topics(&self, ty: &str, many: &[&str], flag: &str) -> RecordingError {
        RecordingError::Format {
            path: self.path.to_path_buf(),
            message: format!(
                "several {ty} topics ({}): choose one with {flag}",
                many.join(", ")
            ),
        }
    }

    fn odom_topic(&self, opts: &RecordingOptions) -> Result<Option<String>, RecordingError> {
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
