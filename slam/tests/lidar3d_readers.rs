//! Readers on small fixtures (written by `fixtures/lidar3d/make_fixtures.py`) and on truncated or
//! malformed copies.

use std::path::{Path, PathBuf};

use slam::lidar3d::io::{self, CloudError, list_sequence, read_cloud};

const POINTS: [[f32; 3]; 6] = [
    [1.5, -2.25, 0.5],
    [3.0, 4.0, -1.0],
    [-7.125, 0.0, 2.75],
    [10.5, 10.5, 10.5],
    [0.25, -0.75, 1.0],
    [-3.5, 8.0, -0.5],
];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/lidar3d")
        .join(name)
}

const ALL: [&str; 8] = [
    "tiny.bin",
    "tiny_ascii.ply",
    "tiny_le.ply",
    "tiny_be.ply",
    "tiny_ascii.pcd",
    "tiny_binary.pcd",
    "tiny_compressed.pcd",
    "tiny_compressed.pcd",
];

#[test]
fn every_fixture_reads_the_same_points() {
    for name in ALL {
        let pts = read_cloud(&fixture(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(pts, POINTS, "{name}");
    }
}

fn format_error(name: &str, bytes: &[u8]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    match read_cloud(&p) {
        Err(CloudError::Format { path, msg }) => {
            assert_eq!(path, p);
            msg
        }
        other => panic!("{name}: expected a format error, got {other:?}"),
    }
}

#[test]
fn truncated_files_give_clear_errors() {
    for name in ALL {
        let bytes = std::fs::read(fixture(name)).unwrap();
        // Cut inside the body (last 7 bytes gone) and inside the header (first 20 bytes only).
        let body_cut = format_error(name, &bytes[..bytes.len() - 7]);
        assert!(
            body_cut.contains("truncated")
                || body_cut.contains("do not fit")
                || body_cut.contains("multiple of 16")
                || body_cut.contains("LZF"),
            "{name}: {body_cut}"
        );
        if !name.ends_with(".bin") {
            let head_cut = format_error(name, &bytes[..20]);
            assert!(head_cut.contains("header"), "{name}: {head_cut}");
        }
    }
}

#[test]
fn malformed_headers_name_the_problem() {
    let ply = std::fs::read_to_string(fixture("tiny_ascii.ply")).unwrap();
    let m = format_error(
        "a.ply",
        ply.replace("format ascii", "format utf16").as_bytes(),
    );
    assert!(m.contains("unknown format"), "{m}");
    let m = format_error(
        "a.ply",
        ply.replace("property double z", "property double w")
            .as_bytes(),
    );
    assert!(m.contains("no 'z' property"), "{m}");
    let m = format_error("a.ply", ply.replace("0 1.5 -2.25", "0 1.5 abc").as_bytes());
    assert!(m.contains("line 13"), "{m}");
    let m = format_error("a.ply", b"plx\n");
    assert!(m.contains("magic"), "{m}");
    let pcd = std::fs::read(fixture("tiny_binary.pcd")).unwrap();
    let pcd_s = String::from_utf8_lossy(&pcd).replace("SIZE 4 4 4 4 2", "SIZE 4 4 4 2");
    let m = format_error("a.pcd", pcd_s.as_bytes());
    assert!(m.contains("same non-zero length"), "{m}");
    // A field of COUNT 0 (the fuzzer found an out-of-range read of such a field).
    let pcd_s = String::from_utf8_lossy(&pcd).replace("COUNT 1 1 1 1 1", "COUNT 1 1 0 1 1");
    let m = format_error("a.pcd", pcd_s.as_bytes());
    assert!(m.contains("COUNT 0, expected at least 1"), "{m}");
    let asc = std::fs::read_to_string(fixture("tiny_ascii.pcd")).unwrap();
    let m = format_error("a.pcd", asc.replace("DATA ascii", "DATA lzma").as_bytes());
    assert!(m.contains("unsupported"), "{m}");
    let m = format_error("a.xyz", b"1 2 3");
    assert!(m.contains("extension"), "{m}");
    // A corrupt LZF stream (back reference before the start of the output).
    let comp = std::fs::read(fixture("tiny_compressed.pcd")).unwrap();
    let body = comp.iter().rposition(|&b| b == b'\n').unwrap() + 1;
    let mut bad = comp.clone();
    bad[body + 8] = 0xE0;
    bad[body + 9] = 0xFF;
    let m = format_error("a.pcd", &bad);
    assert!(m.contains("LZF"), "{m}");
}

#[test]
fn rust_writers_round_trip() {
    let pts: Vec<[f32; 3]> = (0..500)
        .map(|i| [i as f32 * 0.01, (i % 7) as f32, -(i as f32) * 0.5])
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("a.bin", io::kitti_bin_bytes(&pts)),
        ("a.ply", io::ply_bytes(&pts, "ascii")),
        ("b.ply", io::ply_bytes(&pts, "binary_little_endian")),
        ("c.ply", io::ply_bytes(&pts, "binary_big_endian")),
        ("a.pcd", io::pcd_bytes(&pts, "ascii")),
        ("b.pcd", io::pcd_bytes(&pts, "binary")),
        ("c.pcd", io::pcd_bytes(&pts, "binary_compressed")),
    ];
    for (name, bytes) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        assert_eq!(read_cloud(&p).unwrap(), pts, "{name}");
    }
}

#[test]
fn sequences_take_times_from_times_txt_stems_or_index() {
    let dir = tempfile::tempdir().unwrap();
    let bin = io::kitti_bin_bytes(&POINTS);
    for n in ["000002.bin", "000000.bin", "000001.bin"] {
        std::fs::write(dir.path().join(n), &bin).unwrap();
    }
    std::fs::write(dir.path().join("notes.md"), "ignored").unwrap();
    let f = list_sequence(dir.path(), 0.1).unwrap();
    let names: Vec<_> = f
        .iter()
        .map(|f| f.path.file_name().unwrap().to_str().unwrap().to_string())
        .collect();
    assert_eq!(names, ["000000.bin", "000001.bin", "000002.bin"]);
    let stamps: Vec<f64> = f.iter().map(|f| f.stamp).collect();
    assert_eq!(stamps, [0.0, 0.1, 0.2]);

    std::fs::write(
        dir.path().join("times.txt"),
        "0.000000e+00\n1.036e-01\n2.073e-01\n",
    )
    .unwrap();
    let f = list_sequence(dir.path(), 0.1).unwrap();
    assert_eq!(f[2].stamp, 0.2073);
    std::fs::write(dir.path().join("times.txt"), "0\n0.1\n").unwrap();
    let e = list_sequence(dir.path(), 0.1).unwrap_err().to_string();
    assert!(e.contains("2 times for 3 clouds"), "{e}");
    std::fs::write(dir.path().join("times.txt"), "0\nx\n0.2\n").unwrap();
    let e = list_sequence(dir.path(), 0.1).unwrap_err().to_string();
    assert!(e.contains("line 2"), "{e}");

    let d2 = tempfile::tempdir().unwrap();
    for n in ["1700000000.250000.pcd", "1700000000.150000.pcd"] {
        std::fs::write(d2.path().join(n), io::pcd_bytes(&POINTS, "binary")).unwrap();
    }
    let f = list_sequence(d2.path(), 0.1).unwrap();
    assert!(
        (f[0].stamp - 1_700_000_000.15).abs() < 1e-6
            && (f[1].stamp - 1_700_000_000.25).abs() < 1e-6
    );
    let d3 = tempfile::tempdir().unwrap();
    assert!(
        list_sequence(d3.path(), 0.1)
            .unwrap_err()
            .to_string()
            .contains("no point clouds")
    );
}
