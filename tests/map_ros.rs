//! `ganslam map` on ROS recordings: the bundled fixtures (`slam/tests/data/ros/`), its `--mcap`
//! output read back with the `mcap` crate against the map_server map of the same run, and (when
//! `../shared/data/real/bags` is there) the real bags, whose maps `ganslam info` must read.
use std::path::{Path, PathBuf};
use std::process::Command;

fn ganslam() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ganslam"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn map(input: &Path, out: &Path, extra: &[&str]) -> String {
    let st = ganslam()
        .arg("map")
        .arg(input)
        .arg("--config")
        .arg(root().join("configs/slam/carmen.json"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&st.stderr).into_owned();
    assert!(st.status.success(), "{stderr}");
    stderr
}

fn info_reads(yaml: &Path) {
    let st = ganslam().arg("info").arg(yaml).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
}

/// The OccupancyGrid messages of `topic`: (stamp, frame, resolution, width, height, origin xy,
/// data).
type Grid = (f64, String, f32, usize, usize, (f64, f64), Vec<i8>);

fn occupancy_grids(mcap_path: &Path, topic: &str) -> Vec<Grid> {
    let bytes = std::fs::read(mcap_path).unwrap();
    let mut grids = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic != topic {
            continue;
        }
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            ("nav_msgs/msg/OccupancyGrid", "ros2msg")
        );
        assert!(String::from_utf8_lossy(&schema.data).contains("MSG: nav_msgs/MapMetaData"));
        assert_eq!(m.channel.message_encoding, "cdr");
        grids.push(parse_grid(&m.data));
    }
    grids
}

/// A CDR OccupancyGrid, read by hand (independently of the writer's encoder).
fn parse_grid(d: &[u8]) -> Grid {
    assert_eq!(&d[..4], &[0, 1, 0, 0]);
    let b = &d[4..];
    let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
    let stamp = u32_at(0) as f64 + u32_at(4) as f64 * 1e-9;
    let n = u32_at(8) as usize;
    let frame = String::from_utf8(b[12..12 + n - 1].to_vec()).unwrap();
    let mut o = (12 + n).next_multiple_of(4);
    o += 8; // map_load_time
    let res = f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
    let (w, h) = (u32_at(o + 4) as usize, u32_at(o + 8) as usize);
    o = (o + 12).next_multiple_of(8);
    let origin = (f64_at(o), f64_at(o + 8));
    o += 56;
    let len = u32_at(o) as usize;
    let data = b[o + 4..o + 4 + len].iter().map(|&v| v as i8).collect();
    (stamp, frame, res, w, h, origin, data)
}

#[test]
fn map_ros_fixtures_and_replay_the_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let data = root().join("slam/tests/data/ros");
    for (name, scans) in [
        ("turtlebot4_cut", 11),
        ("turtlebot4_cut.mcap", 11),
        ("neato_cut.bag", 9),
    ] {
        let out = dir.path().join(name.replace('.', "_"));
        let mcap_path = out.join("run.mcap");
        let stderr = map(
            &data.join(name),
            &out,
            &[
                "--mcap",
                mcap_path.to_str().unwrap(),
                "--mcap-map-every",
                "3",
            ],
        );
        assert!(
            stderr.contains(&format!("{scans} scans from /scan")),
            "{stderr}"
        );
        info_reads(&out.join("map.yaml"));
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(report["recording"]["scan_topic"], "/scan");

        // The last /map is the map_server map of the same run, rows from the bottom.
        let grids = occupancy_grids(&mcap_path, "/map");
        // A short cut publishes its map at least at the end of the run.
        assert!(!grids.is_empty(), "{name}: no /map messages");
        let (stamp, frame, res, w, h, origin, cells) = grids.last().unwrap().clone();
        let saved = ogm::io::load_map(out.join("map.yaml"))
            .unwrap()
            .to_trinary();
        assert_eq!(frame, "map");
        assert_eq!((w, h), (saved.width(), saved.height()));
        assert!((res as f64 - saved.resolution()).abs() < 1e-6);
        let o = saved.meta().origin;
        assert!((origin.0 - o.x).abs() < 1e-9 && (origin.1 - o.y).abs() < 1e-9);
        let expect: Vec<i8> = (0..h)
            .flat_map(|iy| (0..w).map(move |ix| (ix, iy)))
            .map(|(ix, iy)| match saved.get(ix, iy).unwrap() {
                ogm::Cell::Unknown => -1,
                ogm::Cell::Free => 0,
                ogm::Cell::Occupied => 100,
            })
            .collect();
        assert_eq!(cells, expect, "{name}: /map differs from map.yaml");
        // Walls always; the 9-scan Neato cut makes only 2 mapper nodes, too few misses for
        // a cell to export as free (the whole bag maps 2,419 free cells), so free space is
        // required of the longer TurtleBot cut only.
        assert!(cells.contains(&100), "{name}: no walls in /map");
        assert!(
            name.contains("neato") || cells.contains(&0),
            "{name}: no free cells"
        );
        assert!(stamp > 1e9, "{stamp}");

        // /scan once per scan, /tf with map→odom and odom→base_link, /tf_static, /path.
        let bytes = std::fs::read(&mcap_path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let per_topic = |t: &str| {
            let stats = summary.stats.as_ref().unwrap();
            summary
                .channels
                .values()
                .filter(|c| c.topic == t)
                .map(|c| {
                    stats
                        .channel_message_counts
                        .get(&c.id)
                        .copied()
                        .unwrap_or(0)
                })
                .sum::<u64>()
        };
        assert_eq!(per_topic("/scan"), scans as u64);
        assert_eq!(per_topic("/tf"), scans as u64);
        assert_eq!(per_topic("/tf_static"), 1);
        assert!(per_topic("/path") >= 1);
        // The Header record (opcode 1) after the magic: profile "ros2".
        assert_eq!(bytes[8], 1);
        assert_eq!(&bytes[17..21], &4u32.to_le_bytes());
        assert_eq!(&bytes[21..25], b"ros2");
    }
}

#[test]
fn a_recording_without_a_laser_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let st = ganslam()
        .arg("map")
        .arg(root().join("slam/tests/data/ros/neato_cut.bag"))
        .args(["--scan-topic", "/odom", "--out"])
        .arg(dir.path().join("o"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("neato_cut.bag: topic /odom: message type nav_msgs/Odometry, expected sensor_msgs/LaserScan"), "{err}");
}

/// The real bags (skipped when `../shared/data/real/bags` is absent), on their first 60 scans
/// to keep the test short; docs/mapper-ros.md has the full runs.
#[test]
fn map_real_bags_if_present() {
    let bags: PathBuf = root().join("../shared/data/real/bags");
    if !bags.is_dir() {
        eprintln!("skipping: {} not found", bags.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for name in ["turtlebot4_mac_first_floor", "neato_left_side.bag"] {
        let out = dir.path().join(name.replace('.', "_"));
        map(&bags.join(name), &out, &["--limit", "60"]);
        info_reads(&out.join("map.yaml"));
    }
}
