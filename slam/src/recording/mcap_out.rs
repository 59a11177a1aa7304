//! A mapping run as a ROS 2 MCAP (profile `ros2`, `cdr` messages, `ros2msg` schemas with their
//! definitions), for Foxglove or `ros2 bag play` into RViz: `/map` and `/map_clean`
//! (`nav_msgs/OccupancyGrid`), `/scan`, `/tf` (map→odom→base_link), `/tf_static`
//! (base_link→laser) and `/path` (`nav_msgs/Path`). Built in memory and written atomically.
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use ogm::{Cell, Pose2, TrinaryGrid};

use super::RecordingError;
use crate::LaserScan;

/// Frame names written.
pub const MAP_FRAME: &str = "map";
pub const ODOM_FRAME: &str = "odom";
pub const BASE_FRAME: &str = "base_link";
pub const LASER_FRAME: &str = "laser";

const SEPARATOR: &str =
    "\n================================================================================\n";

const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// `(schema name, main definition, dependencies)` in the rosbag2 layout.
fn definition(main: &str, deps: &[&str]) -> String {
    let mut s = main.to_string();
    for d in deps {
        s += SEPARATOR;
        s += d;
    }
    s
}

fn occupancy_grid_def() -> String {
    definition(
        "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
        &[
            HEADER,
            TIME,
            "MSG: nav_msgs/MapMetaData\nbuiltin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
            POSE,
            POINT,
            QUATERNION,
        ],
    )
}

fn laser_scan_def() -> String {
    definition(
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities\n",
        &[HEADER, TIME],
    )
}

fn tf_message_def() -> String {
    definition(
        "geometry_msgs/TransformStamped[] transforms\n",
        &[
            "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n",
            "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n",
            QUATERNION,
            VECTOR3,
            HEADER,
            TIME,
        ],
    )
}

fn path_def() -> String {
    definition(
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
        &[
            "MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\nPose pose\n",
            POSE,
            POINT,
            QUATERNION,
            HEADER,
            TIME,
        ],
    )
}

/// Latched topics (maps, static transforms) so that a late subscriber such as RViz gets them.
const QOS_LATCHED: &str = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";
const QOS_VOLATILE: &str = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";

/// Little-endian CDR with alignment counted after the 4-byte encapsulation header.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Cdr(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn time(&mut self, t: f64) {
        let sec = t.floor();
        self.i32(sec as i32);
        self.u32((((t - sec) * 1e9).round() as u32).min(999_999_999));
    }
    fn header(&mut self, t: f64, frame: &str) {
        self.time(t);
        self.string(frame);
    }
    /// `Point`/`Vector3` + `Quaternion` of a planar pose.
    fn pose(&mut self, p: &Pose2) {
        for v in [
            p.x,
            p.y,
            0.0,
            0.0,
            0.0,
            (p.yaw / 2.0).sin(),
            (p.yaw / 2.0).cos(),
        ] {
            self.f64(v);
        }
    }
}

/// `nav_msgs/OccupancyGrid` bytes of a trinary grid: rows from the origin (bottom) up,
/// −1 unknown, 0 free, 100 occupied.
pub fn occupancy_grid_cdr(grid: &TrinaryGrid, stamp: f64, frame: &str) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp, frame);
    c.time(stamp);
    let meta = grid.meta();
    c.f32(meta.resolution as f32);
    c.u32(grid.width() as u32);
    c.u32(grid.height() as u32);
    c.pose(&meta.origin);
    c.u32(grid.data().len() as u32);
    c.0.extend(grid.data().iter().map(|cell| match cell {
        Cell::Unknown => 0xffu8,
        Cell::Free => 0,
        Cell::Occupied => 100,
    }));
    c.0
}

fn laser_scan_cdr(scan: &LaserScan, frame: &str) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(scan.timestamp, frame);
    let n = scan.ranges.len();
    let last = scan.angle(n.saturating_sub(1));
    for v in [scan.angle_min, last, scan.angle_increment, 0.0, 0.0, 0.0] {
        c.f32(v as f32);
    }
    c.f32(scan.range_max as f32);
    c.u32(n as u32);
    for &r in &scan.ranges {
        c.f32(r);
    }
    c.u32(0);
    c.0
}

fn tf_cdr(stamp: f64, edges: &[(&str, &str, Pose2)]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.u32(edges.len() as u32);
    for (parent, child, p) in edges {
        c.header(stamp, parent);
        c.string(child);
        c.pose(p);
    }
    c.0
}

fn path_cdr(stamp: f64, poses: &[(f64, Pose2)]) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(stamp, MAP_FRAME);
    c.u32(poses.len() as u32);
    for (t, p) in poses {
        c.header(*t, MAP_FRAME);
        c.pose(p);
    }
    c.0
}

/// The topics written.
#[derive(Clone, Copy)]
enum Topic {
    Map,
    MapClean,
    Scan,
    Tf,
    TfStatic,
    Path,
}

/// A run being recorded.
pub struct McapRun {
    path: PathBuf,
    writer: mcap::Writer<Cursor<Vec<u8>>>,
    channels: [u16; 6],
    sequence: u32,
    base_from_laser: Pose2,
    /// The latest correction, kept while the motion filter drops scans.
    map_from_odom: Pose2,
}

impl McapRun {
    /// Start a run that [`McapRun::finish`] writes to `path`; the laser sits at
    /// `base_from_laser` (written once on `/tf_static` at `start` s).
    pub fn new(path: &Path, base_from_laser: Pose2, start: f64) -> Result<Self, RecordingError> {
        let err = |e: mcap::McapError| write_error(path, e.to_string());
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library("ganslam")
            .compression(Some(mcap::Compression::Zstd));
        let mut writer = opts.create(Cursor::new(Vec::new())).map_err(err)?;
        let mut channel = |topic: &str, ty: &str, def: String, latched: bool| {
            let schema = writer.add_schema(ty, "ros2msg", def.as_bytes())?;
            let qos = if latched { QOS_LATCHED } else { QOS_VOLATILE };
            let meta = BTreeMap::from([("offered_qos_profiles".to_string(), qos.to_string())]);
            writer.add_channel(schema, topic, "cdr", &meta)
        };
        let channels = [
            channel(
                "/map",
                "nav_msgs/msg/OccupancyGrid",
                occupancy_grid_def(),
                true,
            ),
            channel(
                "/map_clean",
                "nav_msgs/msg/OccupancyGrid",
                occupancy_grid_def(),
                true,
            ),
            channel(
                "/scan",
                "sensor_msgs/msg/LaserScan",
                laser_scan_def(),
                false,
            ),
            channel("/tf", "tf2_msgs/msg/TFMessage", tf_message_def(), false),
            channel(
                "/tf_static",
                "tf2_msgs/msg/TFMessage",
                tf_message_def(),
                true,
            ),
            channel("/path", "nav_msgs/msg/Path", path_def(), false),
        ];
        let mut ids = [0u16; 6];
        for (id, c) in ids.iter_mut().zip(channels) {
            *id = c.map_err(err)?;
        }
        let mut run = McapRun {
            path: path.to_path_buf(),
            writer,
            channels: ids,
            sequence: 0,
            base_from_laser,
            map_from_odom: Pose2::default(),
        };
        run.tf_static(start, base_from_laser)?;
        Ok(run)
    }

    /// One scan of the run: `/scan`, and `/tf` with the mapper's `map_from_laser` for it
    /// (`None`: the motion filter dropped it, so the previous correction holds).
    pub fn record_scan(
        &mut self,
        scan: &LaserScan,
        map_from_laser: Option<Pose2>,
    ) -> Result<(), RecordingError> {
        let laser_from_base = self.base_from_laser.inverse();
        let odom_from_base = scan.odom.compose(&laser_from_base);
        if let Some(p) = map_from_laser {
            let map_from_base = p.compose(&laser_from_base);
            self.map_from_odom = map_from_base.compose(&odom_from_base.inverse());
        }
        self.scan(scan)?;
        self.tf(scan.timestamp, self.map_from_odom, odom_from_base)
    }

    /// `/path` from laser poses in the map frame (as base_link poses).
    pub fn path_of_laser(
        &mut self,
        stamp: f64,
        poses: &[(f64, Pose2)],
    ) -> Result<(), RecordingError> {
        let laser_from_base = self.base_from_laser.inverse();
        let base: Vec<(f64, Pose2)> = poses
            .iter()
            .map(|(t, p)| (*t, p.compose(&laser_from_base)))
            .collect();
        self.path(stamp, &base)
    }

    fn write(&mut self, topic: Topic, stamp: f64, data: &[u8]) -> Result<(), RecordingError> {
        let ns = (stamp.max(0.0) * 1e9).round() as u64;
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic as usize],
            sequence: self.sequence,
            log_time: ns,
            publish_time: ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| write_error(&self.path, e.to_string()))
    }

    pub fn scan(&mut self, scan: &LaserScan) -> Result<(), RecordingError> {
        self.write(
            Topic::Scan,
            scan.timestamp,
            &laser_scan_cdr(scan, LASER_FRAME),
        )
    }

    /// `map→odom` and `odom→base_link` at `stamp`.
    pub fn tf(
        &mut self,
        stamp: f64,
        map_from_odom: Pose2,
        odom_from_base: Pose2,
    ) -> Result<(), RecordingError> {
        let edges = [
            (MAP_FRAME, ODOM_FRAME, map_from_odom),
            (ODOM_FRAME, BASE_FRAME, odom_from_base),
        ];
        self.write(Topic::Tf, stamp, &tf_cdr(stamp, &edges))
    }

    /// `base_link→laser`.
    pub fn tf_static(&mut self, stamp: f64, base_from_laser: Pose2) -> Result<(), RecordingError> {
        let edges = [(BASE_FRAME, LASER_FRAME, base_from_laser)];
        self.write(Topic::TfStatic, stamp, &tf_cdr(stamp, &edges))
    }

    /// `/map`, or `/map_clean` when `clean`.
    pub fn map(
        &mut self,
        stamp: f64,
        grid: &TrinaryGrid,
        clean: bool,
    ) -> Result<(), RecordingError> {
        let topic = if clean { Topic::MapClean } else { Topic::Map };
        self.write(topic, stamp, &occupancy_grid_cdr(grid, stamp, MAP_FRAME))
    }

    /// `/path`: `map_from_base` poses.
    pub fn path(&mut self, stamp: f64, poses: &[(f64, Pose2)]) -> Result<(), RecordingError> {
        self.write(Topic::Path, stamp, &path_cdr(stamp, poses))
    }

    /// Close the file and write it atomically.
    pub fn finish(self) -> Result<(), RecordingError> {
        let McapRun {
            path, mut writer, ..
        } = self;
        writer
            .finish()
            .map_err(|e| write_error(&path, e.to_string()))?;
        let bytes = writer.into_inner().into_inner();
        ogm::io::write_atomic(&path, &bytes).map_err(|source| RecordingError::Io { path, source })
    }
}

fn write_error(path: &Path, message: String) -> RecordingError {
    RecordingError::Format {
        path: path.to_path_buf(),
        message: format!("cannot write MCAP: {message}"),
    }
}
