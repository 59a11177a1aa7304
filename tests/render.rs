//! `ganslam render` end to end: the bundled samples into a temp folder, each map loaded back
//! with `ogm::io::load_map` and compared cell by cell with the library's rasterizer; a folder
//! with a bad plan renders the good ones, lists the bad one and exits non-zero.
use std::path::Path;
use std::process::Command;

use houseexpo::{PlanSource, RasterOptions, rasterize};
use ogm::io::load_map;

const BIN: &str = env!("CARGO_BIN_EXE_ganslam");
const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/houseexpo/samples");

/// Width and height from a PNG's IHDR chunk.
fn png_size(path: &Path) -> (usize, usize) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) as usize;
    (be(16), be(20))
}

#[test]
fn render_samples_round_trips_through_map_server_files() {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args([
            "render",
            SAMPLES,
            "--resolution",
            "0.05",
            "--border",
            "2",
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("rendered 10 plans, 0 failed"), "{stderr}");

    let opts = RasterOptions {
        resolution: 0.05,
        border_cells: 2,
        ..RasterOptions::default()
    };
    let mut n = 0;
    for item in PlanSource::open(SAMPLES).unwrap().iter() {
        let (name, plan) = item.unwrap();
        let want = rasterize(&plan, &opts).unwrap();
        let map = load_map(out.path().join(format!("{name}.yaml"))).unwrap();
        assert!(out.path().join(format!("{name}.pgm")).is_file());
        assert_eq!(
            png_size(&out.path().join(format!("{name}.png"))),
            (want.width(), want.height())
        );
        let got = map.to_trinary();
        assert_eq!(got.data(), want.data(), "{name}: cells");
        assert_eq!(map.counts(), want.counts());
        assert_eq!(
            (map.meta.width, map.meta.height),
            (want.width(), want.height())
        );
        assert!((map.meta.resolution - 0.05).abs() < 1e-12);
        assert!((map.meta.origin.x - want.meta().origin.x).abs() < 1e-9);
        assert!((map.meta.origin.y - want.meta().origin.y).abs() < 1e-9);
        n += 1;
    }
    assert_eq!(n, 10);
    // Hand-checked numbers for the smallest plan (a24e5d6b…, 3.72 m × 2.68 m box).
    let map = load_map(out.path().join("a24e5d6b82e244357f688ca1a57b5806.yaml")).unwrap();
    let (unknown, free, occupied) = map.counts();
    assert_eq!(unknown, 0);
    assert_eq!((map.meta.width, map.meta.height), (74 + 4, 53 + 4));
    assert_eq!(free + occupied, 78 * 57);
    // Regression pin (the cell-by-cell match above is the real check); free cells cannot
    // exceed the 75 × 54 lattice points of the plan's bbox.
    assert_eq!((free, occupied), (3632, 814));
    assert!(free <= 75 * 54);
    // Nothing half-written is left behind.
    let leftovers = std::fs::read_dir(out.path())
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .filter(|e| e.as_ref().unwrap().file_name() != ".ganslam-out")
        .count();
    assert_eq!(leftovers, 0, "temporary files left behind");
}

#[test]
fn render_skips_bad_plans_lists_them_and_fails() {
    let input = tempfile::tempdir().unwrap();
    for name in [
        "a24e5d6b82e244357f688ca1a57b5806",
        "1f99717550c31ae321ca2313edceedcc",
    ] {
        std::fs::copy(
            Path::new(SAMPLES).join(format!("{name}.json")),
            input.path().join(format!("{name}.json")),
        )
        .unwrap();
    }
    std::fs::write(input.path().join("broken.json"), "{\"verts\": [[0, 0]]").unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .arg("render")
        .arg(input.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(stderr.contains("rendered 2 plans, 1 failed"), "{stderr}");
    assert!(
        stderr.contains("broken.json: malformed JSON at line 1"),
        "{stderr}"
    );
    assert!(
        out.path()
            .join("a24e5d6b82e244357f688ca1a57b5806.yaml")
            .is_file()
    );
    assert!(!out.path().join("broken.yaml").exists());

    // --split with the bundled lists, --limit.
    let out2 = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args([
            "render", SAMPLES, "--split", "test", "--limit", "1", "--out",
        ])
        .arg(out2.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let files: Vec<String> = std::fs::read_dir(out2.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f != ".ganslam-out")
        .collect();
    assert_eq!(files.len(), 3, "{files:?}");
    assert!(
        files
            .iter()
            .all(|f| f.starts_with("1f99717550c31ae321ca2313edceedcc."))
    );
}
