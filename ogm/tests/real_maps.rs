//! Loading the real maps in `../shared/data/real/maps/` (skipped with a message when absent).
//!
//! Expected counts were computed independently with PIL + numpy from Nav2's formula
//! (`shade` = channel mean, alpha averaged in for trinary; `occ = 1 − shade`; strict thresholds).
use std::path::PathBuf;

use ogm::io::{MapParams, SaveOptions, load_image_as_map, load_map, save_map};
use ogm::{Cell, Thresholds};

fn maps_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/real/maps");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "SKIP: {} not found; real-map tests need ../shared/data/real/maps",
            dir.display()
        );
        None
    }
}

fn params(resolution: f64, occupied: f64, free: f64) -> MapParams {
    MapParams {
        thresholds: Thresholds { occupied, free },
        ..MapParams::new(resolution)
    }
}

#[test]
fn willow_full_pgm_at_a_tenth_of_a_metre() {
    let Some(dir) = maps_dir() else { return };
    let path = dir.join("willow-full.pgm");
    // Defaults (0.65 / 0.196): Willow's grey-206 outside reads as free (occ 0.192 < 0.196).
    let m = load_image_as_map(&path, &params(0.1, 0.65, 0.196)).unwrap();
    assert_eq!((m.meta.width, m.meta.height), (540, 587));
    assert_eq!(m.counts(), (8095, 300466, 8419));
    // free_thresh 0.1 keeps the outside unknown.
    let m = load_image_as_map(&path, &params(0.1, 0.65, 0.1)).unwrap();
    assert_eq!(m.counts(), (170429, 138132, 8419));
    // First occupied pixel in image order is (row 16, column 368) → grid (368, 587 − 1 − 16).
    let t = m.to_trinary();
    assert_eq!(t.get(368, 570), Some(&Cell::Occupied));
    let extent = (
        m.meta.width as f64 * m.meta.resolution,
        m.meta.height as f64 * m.meta.resolution,
    );
    assert!((extent.0 - 54.0).abs() < 1e-9 && (extent.1 - 58.7).abs() < 1e-9);

    // Save and reload through map_server files: identical classes.
    let out = tempfile::tempdir().unwrap();
    let y = out.path().join("willow.yaml");
    save_map(&y, &t, &SaveOptions::default()).unwrap();
    assert_eq!(load_map(&y).unwrap().to_trinary(), t);
}

#[test]
fn intel_pngs_rgb_and_grey_alpha() {
    let Some(dir) = maps_dir() else { return };
    // ipa_intel_map.png (RGB): free 255, unknown 230, walls 127 → needs free 0.05 / occupied 0.4.
    let m = load_image_as_map(dir.join("ipa_intel_map.png"), &params(0.05, 0.4, 0.05)).unwrap();
    assert_eq!((m.meta.width, m.meta.height), (586, 587));
    assert_eq!(m.counts(), (132285, 193628, 18069));
    assert_eq!(m.to_trinary().get(366, 587 - 1 - 1), Some(&Cell::Occupied));
    // With map_server's defaults its walls (occ 0.502) are all unknown.
    let d = load_image_as_map(dir.join("ipa_intel_map.png"), &params(0.05, 0.65, 0.196)).unwrap();
    assert_eq!(d.counts().2, 0);

    // Grey+alpha PNG, opaque alpha averaged in (Nav2 trinary).
    let m = load_image_as_map(
        dir.join("intel_map_from_rbpf-slam_mrpt.png"),
        &params(0.05, 0.65, 0.196),
    )
    .unwrap();
    assert_eq!((m.meta.width, m.meta.height), (1044, 1026));
    assert_eq!(m.counts(), (752984, 298686, 19474));

    let m = load_image_as_map(dir.join("ipa_lab_a.png"), &params(0.05, 0.65, 0.196)).unwrap();
    assert_eq!(m.counts(), (164170, 181531, 23884));
}
