//! ROS recording readers on the fixtures cut from the real bags (`tests/data/ros/SOURCE.md`),
//! against the values `rosbags` (an independent Python reader) decodes from the same bytes
//! (`scripts/cut_ros_fixtures.py` prints them), and on damaged copies of them.
// The expected values are written as rosbags prints them (f64 repr of f32 fields, full stamps).
#![allow(clippy::excessive_precision)]
use std::path::{Path, PathBuf};

use slam::recording::{
    self, Format, OdometrySource, RecordingError, RecordingOptions, Wire, read_container,
    read_recording,
};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/ros")
        .join(name)
}

/// The real bags in `../shared/data/real/bags`, or `None` (with a message) when absent.
fn real_bags() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/real/bags");
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found", p.display());
        None
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// First message of `topic` in the container.
fn first(c: &recording::Container, topic: &str) -> Vec<u8> {
    c.messages
        .iter()
        .find(|m| m.topic == topic)
        .unwrap_or_else(|| panic!("no {topic}"))
        .data
        .clone()
}

fn count(c: &recording::Container, topic: &str) -> usize {
    c.topics
        .iter()
        .find(|t| t.name == topic)
        .map_or(0, |t| t.count)
}

/// TurtleBot 4 values (rosbags): identical in the db3 and its MCAP conversion.
fn check_turtlebot_messages(path: &Path, format: Format) {
    let (f, c) = read_container(path).unwrap();
    assert_eq!(f, format);
    assert_eq!(c.wire, Wire::Cdr);
    assert!(c.truncated.is_none());
    for (topic, n) in [("/scan", 11), ("/odom", 30), ("/tf", 30), ("/tf_static", 2)] {
        assert_eq!(count(&c, topic), n, "{topic}");
    }
    let s = recording::decode::laser_scan(&first(&c, "/scan"), c.wire).unwrap();
    assert_eq!(s.header.frame_id, "rplidar_link");
    assert!(close(s.header.stamp, 1663967395.637406580, 1e-6));
    assert_eq!(s.angle_min, -3.1241393089294434_f32);
    assert_eq!(s.angle_increment, 0.008714509196579456_f32);
    assert_eq!(s.range_min, 0.15000000596046448_f32);
    assert_eq!(s.range_max, 12.0);
    assert_eq!(s.ranges.len(), 720);
    assert_eq!(s.ranges.iter().filter(|r| !r.is_finite()).count(), 173);
    assert_eq!(
        (s.ranges[0], s.ranges[100], s.ranges[300]),
        (1.75, 6.224, 2.616)
    );

    let o = recording::decode::odometry(&first(&c, "/odom"), c.wire).unwrap();
    assert_eq!(
        (o.header.frame_id.as_str(), o.child_frame_id.as_str()),
        ("odom", "base_link")
    );
    assert!(close(o.header.stamp, 1663967395.506221681, 1e-6));
    let t = o.pose.translation.vector;
    assert_eq!(
        [t.x, t.y, t.z],
        [7.491466999053955, -8.42591381072998, 0.05298824608325958]
    );
    let q = o.pose.rotation.quaternion();
    let expect = [
        0.0006470442749559879,
        0.005641087889671326,
        -0.5367457866668701,
        0.8437249064445496,
    ];
    for (a, b) in [q.i, q.j, q.k, q.w].iter().zip(expect) {
        assert!(close(*a, b, 1e-9), "{a} vs {b}");
    }

    let tf = recording::decode::tf_message(&first(&c, "/tf"), c.wire).unwrap();
    assert_eq!(tf.len(), 2);
    assert_eq!(tf[1].child_frame_id, "base_footprint");
    let p = tf[1].transform.translation.vector;
    assert_eq!(
        [p.x, p.y, p.z],
        [7.491668425149168, -8.426034604679902, 0.0]
    );
    let st = recording::decode::tf_message(&first(&c, "/tf_static"), c.wire).unwrap();
    assert_eq!(st.len(), 33);
    assert_eq!(
        (
            st[0].header.frame_id.as_str(),
            st[0].child_frame_id.as_str()
        ),
        ("base_link", "bump_front_center")
    );
    assert_eq!(st[0].transform.translation.vector.z, 0.039200000000000006);
}

#[test]
fn db3_messages_decode_as_rosbags_reads_them() {
    check_turtlebot_messages(&fixture("turtlebot4_cut"), Format::Rosbag2);
    check_turtlebot_messages(
        &fixture("turtlebot4_cut/turtlebot4_cut.db3"),
        Format::Rosbag2,
    );
}

#[test]
fn mcap_messages_decode_as_rosbags_reads_them() {
    check_turtlebot_messages(&fixture("turtlebot4_cut.mcap"), Format::Mcap);
}

#[test]
fn ros1_bz2_bag_messages_decode_as_rosbags_reads_them() {
    let (f, c) = read_container(&fixture("neato_cut.bag")).unwrap();
    assert_eq!((f, c.wire), (Format::Ros1Bag, Wire::Ros1));
    for (topic, n) in [
        ("/scan", 9),
        ("/stable_scan", 10),
        ("/odom", 14),
        ("/tf", 54),
    ] {
        assert_eq!(count(&c, topic), n, "{topic}");
    }
    let s = recording::decode::laser_scan(&first(&c, "/scan"), c.wire).unwrap();
    assert_eq!(s.header.frame_id, "base_laser_link");
    assert!(close(s.header.stamp, 1538846124.339034080, 1e-6));
    assert_eq!(
        (s.angle_min, s.angle_increment),
        (-3.1415927410125732, 0.01745329238474369)
    );
    assert_eq!((s.range_min, s.range_max), (0.019999999552965164, 5.0));
    assert_eq!(s.ranges.len(), 361);
    assert_eq!(
        (s.ranges[0], s.ranges[100], s.ranges[300]),
        (0.966, 0.341, 1.716)
    );

    let o = recording::decode::odometry(&first(&c, "/odom"), c.wire).unwrap();
    assert!(close(o.header.stamp, 1538846124.226732015, 1e-6));
    let t = o.pose.translation.vector;
    assert_eq!([t.x, t.y], [-0.1367661375961326, -0.7176213432467387]);
    assert!(close(
        o.pose.rotation.quaternion().w,
        -0.330149298319482,
        1e-12
    ));

    let tf = recording::decode::tf_message(&first(&c, "/tf"), c.wire).unwrap();
    assert_eq!(
        (
            tf[0].header.frame_id.as_str(),
            tf[0].child_frame_id.as_str()
        ),
        ("base_link", "base_laser_link")
    );
    assert!(close(tf[0].header.stamp, 1538846124.241076536, 1e-6));
    assert_eq!(tf[0].transform.translation.vector.x, -0.1016);
}

#[test]
fn turtlebot_scans_get_interpolated_laser_poses() {
    for path in [fixture("turtlebot4_cut"), fixture("turtlebot4_cut.mcap")] {
        let rec = read_recording(&path, &RecordingOptions::default()).unwrap();
        assert_eq!(rec.scan_topic, "/scan");
        assert_eq!(rec.odometry, OdometrySource::Topic("/odom".into()));
        assert_eq!(
            (rec.base_frame.as_str(), rec.laser_frame.as_str()),
            ("base_link", "rplidar_link")
        );
        let m = rec.base_from_laser;
        assert!(
            close(m.x, 0.00393584, 1e-6) && close(m.y, 0.0, 1e-6),
            "{m:?}"
        );
        assert!(close(m.yaw, std::f64::consts::FRAC_PI_2, 1e-9), "{m:?}");
        assert_eq!(rec.scans.len(), 11);
        let s = &rec.scans[0];
        // 173 Inf plus 9 above range_max: 182 no-returns.
        assert_eq!(s.ranges.iter().filter(|r| !r.is_finite()).count(), 182);
        assert_eq!(s.ranges[0], 1.75);
        // Python (2-D interpolation of /odom, composed with the mount); the 3-D composition
        // differs by the lidar's 0.14 m height times the base's ~0.6° tilt.
        assert!(
            close(s.odom.x, 7.509654972, 3e-3) && close(s.odom.y, -8.464755990, 3e-3),
            "{:?}",
            s.odom
        );
        assert!(close(s.odom.yaw, 0.438665675, 1e-3), "{:?}", s.odom);
        assert!(
            rec.scans
                .windows(2)
                .all(|w| w[0].timestamp < w[1].timestamp)
        );
    }
}

#[test]
fn neato_prefers_scan_among_three_and_mounts_the_laser_backwards() {
    let rec = read_recording(&fixture("neato_cut.bag"), &RecordingOptions::default()).unwrap();
    assert_eq!(rec.scan_topic, "/scan");
    assert_eq!(rec.scans.len(), 9);
    assert!(close(rec.base_from_laser.x, -0.1016, 1e-9));
    assert!(close(
        rec.base_from_laser.yaw.abs(),
        std::f64::consts::PI,
        1e-5
    ));
    let s = &rec.scans[0];
    // Zeros (the Neato's no-return) are below range_min.
    assert_eq!(s.ranges.iter().filter(|r| !r.is_finite()).count(), 94);
    assert!(
        close(s.odom.x, -0.086976604, 1e-6) && close(s.odom.y, -0.678658036, 1e-6),
        "{:?}",
        s.odom
    );
    // The mount's quaternion (w = -1.3e-6) turns it 2.7e-6 rad short of pi.
    assert!(close(s.odom.yaw, 0.668903881, 1e-5), "{:?}", s.odom);

    // The other LaserScan topic, and odometry from /tf instead of /odom: same poses.
    let opts = RecordingOptions {
        scan_topic: Some("/stable_scan".into()),
        odom_frame: Some("odom".into()),
        ..Default::default()
    };
    let tf = read_recording(&fixture("neato_cut.bag"), &opts).unwrap();
    assert_eq!(tf.odometry, OdometrySource::Tf);
    assert_eq!(tf.scan_topic, "/stable_scan");
    let via_topic = read_recording(
        &fixture("neato_cut.bag"),
        &RecordingOptions {
            scan_topic: Some("/stable_scan".into()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(tf.scans.len(), via_topic.scans.len());
    for (a, b) in tf.scans.iter().zip(&via_topic.scans) {
        assert!(
            close(a.odom.x, b.odom.x, 2e-3) && close(a.odom.yaw, b.odom.yaw, 2e-3),
            "{:?} vs {:?}",
            a.odom,
            b.odom
        );
    }
}

// ---- bad input ----

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// A copy of the TurtleBot db3 folder with `sql` run on it.
fn edited_db3(dir: &Path, sql: &str) -> PathBuf {
    let bag = dir.join("bag");
    copy_dir(&fixture("turtlebot4_cut"), &bag);
    let db = rusqlite::Connection::open(bag.join("turtlebot4_cut.db3")).unwrap();
    db.execute_batch(sql).unwrap();
    bag
}

fn err(path: &Path, opts: &RecordingOptions) -> String {
    match read_recording(path, opts) {
        Ok(r) => panic!(
            "{} read without error: {} scans",
            path.display(),
            r.scans.len()
        ),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_bag_without_a_laser_topic_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let bag = edited_db3(
        dir.path(),
        "DELETE FROM messages WHERE topic_id = (SELECT id FROM topics WHERE name = '/scan');
         DELETE FROM topics WHERE name = '/scan';",
    );
    let e = err(&bag, &RecordingOptions::default());
    assert!(
        e.contains("turtlebot4_cut.db3") || e.contains(&*bag.to_string_lossy()),
        "{e}"
    );
    assert!(e.contains("no sensor_msgs/LaserScan topic"), "{e}");
    assert!(e.contains("/odom (nav_msgs/Odometry)"), "{e}");
    if let Some(real) = real_bags() {
        let e = err(
            &real.join("nav2_turtlebot.mcap"),
            &RecordingOptions::default(),
        );
        assert!(
            e.contains("nav2_turtlebot.mcap") && e.contains("no sensor_msgs/LaserScan"),
            "{e}"
        );
    }
}

#[test]
fn an_unknown_or_wrong_message_type_names_the_topic() {
    let dir = tempfile::tempdir().unwrap();
    let bag = edited_db3(
        dir.path(),
        "UPDATE topics SET type = 'acme_msgs/msg/Lidar' WHERE name = '/scan';",
    );
    let opts = RecordingOptions {
        scan_topic: Some("/scan".into()),
        ..Default::default()
    };
    let e = err(&bag, &opts);
    assert!(
        e.contains("topic /scan: message type acme_msgs/Lidar, expected sensor_msgs/LaserScan"),
        "{e}"
    );
    let opts = RecordingOptions {
        scan_topic: Some("/odom".into()),
        ..Default::default()
    };
    let e = err(&fixture("turtlebot4_cut"), &opts);
    assert!(
        e.contains("turtlebot4_cut: topic /odom: message type nav_msgs/Odometry"),
        "{e}"
    );
    let opts = RecordingOptions {
        scan_topic: Some("/nope".into()),
        ..Default::default()
    };
    let e = err(&fixture("neato_cut.bag"), &opts);
    assert!(
        e.contains("neato_cut.bag: topic /nope: no such topic"),
        "{e}"
    );
}

#[test]
fn a_missing_metadata_yaml_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    copy_dir(&fixture("turtlebot4_cut"), &bag);
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    let e = err(&bag, &RecordingOptions::default());
    assert!(
        e.contains("needs metadata.yaml") && e.contains("turtlebot4_cut.db3"),
        "{e}"
    );
    assert!(e.starts_with(&*bag.to_string_lossy()), "{e}");
}

#[test]
fn backwards_stamps_are_an_error_naming_topic_and_message() {
    let dir = tempfile::tempdir().unwrap();
    // Give the second scan row the last scan's bytes: its header stamp jumps ahead, and the
    // third scan's then goes backwards.
    let bag = edited_db3(
        dir.path(),
        "UPDATE messages SET data = (SELECT data FROM messages WHERE topic_id = (SELECT id FROM topics WHERE name = '/scan') ORDER BY timestamp DESC LIMIT 1)
         WHERE id = (SELECT id FROM messages WHERE topic_id = (SELECT id FROM topics WHERE name = '/scan') ORDER BY timestamp LIMIT 1 OFFSET 1);",
    );
    let e = err(&bag, &RecordingOptions::default());
    assert!(e.contains("topic /scan: message 2 has header stamp"), "{e}");
    assert!(e.contains("must not go backwards"), "{e}");
}

fn truncated_copy(src: &Path, dir: &Path, keep: f64) -> PathBuf {
    let bytes = std::fs::read(src).unwrap();
    let dst = dir.join(src.file_name().unwrap());
    std::fs::write(&dst, &bytes[..(bytes.len() as f64 * keep) as usize]).unwrap();
    dst
}

#[test]
fn truncated_recordings_map_what_they_hold() {
    let dir = tempfile::tempdir().unwrap();
    for src in [fixture("neato_cut.bag"), fixture("turtlebot4_cut.mcap")] {
        let full = read_recording(&src, &RecordingOptions::default()).unwrap();
        let cut = truncated_copy(&src, dir.path(), 0.6);
        let rec = read_recording(&cut, &RecordingOptions::default()).unwrap();
        assert!(
            !rec.scans.is_empty() && rec.scans.len() < full.scans.len(),
            "{}: {} of {}",
            src.display(),
            rec.scans.len(),
            full.scans.len()
        );
        assert_eq!(rec.scans[0], full.scans[0]);
        let w = rec.warnings.join("; ");
        assert!(
            w.contains("truncated") && w.contains(&*cut.to_string_lossy()),
            "{w}"
        );
        // Cut before any scan: one clear error naming the file.
        let stub = truncated_copy(&src, dir.path(), 0.02);
        let e = err(&stub, &RecordingOptions::default());
        assert!(e.starts_with(&*stub.to_string_lossy()), "{e}");
    }
}

/// The byte offsets of the top-level chunk records of an MCAP file.
fn mcap_chunks(b: &[u8]) -> Vec<usize> {
    let (mut at, mut chunks) = (8, Vec::new());
    while at + 9 <= b.len() {
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
        if b[at] == 0x06 {
            chunks.push(at);
        }
        at += 9 + len;
    }
    chunks
}

#[test]
fn an_mcap_chunk_claiming_a_huge_size_ends_the_read_there() {
    // The `mcap` crate allocates a chunk's claimed uncompressed size before checking it: the
    // fuzzer's capacity overflow (u64::MAX) and an allocation abort (1 TiB).
    let src = fixture("turtlebot4_cut.mcap");
    let full = read_recording(&src, &RecordingOptions::default()).unwrap();
    let bytes = std::fs::read(&src).unwrap();
    let chunks = mcap_chunks(&bytes);
    assert_eq!(chunks.len(), 7);
    let dir = tempfile::tempdir().unwrap();
    for claim in [u64::MAX, 1 << 40] {
        let mut b = bytes.clone();
        let size_at = chunks[4] + 9 + 16;
        b[size_at..size_at + 8].copy_from_slice(&claim.to_le_bytes());
        let p = dir.path().join("damaged.mcap");
        std::fs::write(&p, &b).unwrap();
        let rec = read_recording(&p, &RecordingOptions::default()).unwrap();
        assert!(
            !rec.scans.is_empty() && rec.scans.len() < full.scans.len(),
            "{} of {}",
            rec.scans.len(),
            full.scans.len()
        );
        assert_eq!(rec.scans[0], full.scans[0]);
        let w = rec.warnings.join("; ");
        assert!(
            w.contains(&format!("claims {claim} bytes")) && w.contains("damaged.mcap"),
            "{w}"
        );
    }
}

#[test]
fn fuzzed_mcap_files_read_without_abort() {
    // Two inputs the fuzzer found: each once panicked or aborted inside the `mcap` crate.
    for name in ["chunk_size_overflow.mcap", "inner_record_huge.mcap"] {
        let p = fixture(&format!("fuzz/{name}"));
        match read_recording(&p, &RecordingOptions::default()) {
            Ok(rec) => assert!(
                rec.warnings.iter().any(|w| w.contains(name)),
                "{name}: {:?}",
                rec.warnings
            ),
            Err(e) => assert!(e.to_string().contains(name), "{e}"),
        }
    }
}

#[test]
fn a_truncated_db3_is_an_error_naming_it_or_maps_what_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("bag");
    copy_dir(&fixture("turtlebot4_cut"), &bag);
    let db = bag.join("turtlebot4_cut.db3");
    let bytes = std::fs::read(&db).unwrap();
    std::fs::write(&db, &bytes[..bytes.len() / 2]).unwrap();
    match read_recording(&bag, &RecordingOptions::default()) {
        Ok(rec) => {
            assert!(rec.scans.len() < 11);
            assert!(
                rec.warnings.join(" ").contains("truncated"),
                "{:?}",
                rec.warnings
            );
        }
        Err(e) => assert!(e.to_string().contains("turtlebot4_cut.db3"), "{e}"),
    }
}

#[test]
fn not_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.bag");
    std::fs::write(&p, b"hello").unwrap();
    let e = read_recording(&p, &RecordingOptions::default()).unwrap_err();
    assert!(matches!(e, RecordingError::Format { .. }));
    assert!(e.to_string().contains("not a recording"), "{e}");
    assert!(!recording::is_recording(&p));
    assert!(recording::is_recording(&fixture("turtlebot4_cut")));
}

#[test]
fn real_bags_read_whole() {
    let Some(real) = real_bags() else { return };
    let tb = read_recording(
        &real.join("turtlebot4_mac_first_floor"),
        &RecordingOptions::default(),
    )
    .unwrap();
    // The first scans precede the first /odom message by 0.2 s.
    assert_eq!(tb.scans.len() + tb.scans_without_odometry, 357);
    assert!(tb.scans.len() >= 350, "{}", tb.scans.len());
    let neato = read_recording(
        &real.join("neato_left_side.bag"),
        &RecordingOptions::default(),
    )
    .unwrap();
    assert_eq!(neato.scans.len() + neato.scans_without_odometry, 174);
    assert!(neato.warnings.is_empty(), "{:?}", neato.warnings);
    // Odometry path lengths as SOURCE.md gives them (8.35 m and 4.8 m, of the base).
    for (rec, metres) in [(&tb, 8.35), (&neato, 4.8)] {
        let base: Vec<ogm::Pose2> = rec
            .scans
            .iter()
            .map(|s| s.odom.compose(&rec.base_from_laser.inverse()))
            .collect();
        let len: f64 = base
            .windows(2)
            .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y))
            .sum();
        assert!(
            (len - metres).abs() < 0.5,
            "{}: {len} m",
            rec.path.display()
        );
    }
}
