//! map_server YAML + image I/O: round trips, Nav2's pixel interpretation, and bad input.
use std::path::Path;

use ogm::io::{
    MapIoError, MapMode, MapParams, Overlay, SaveOptions, load_image_as_map, load_map, save_map,
    save_prob_map, write_png_preview,
};
use ogm::{Cell, Grid, GridMeta, Pose2, Thresholds};

/// A 7×5 map with every class, asymmetric so that a missing row flip or transpose shows.
fn sample_grid() -> ogm::TrinaryGrid {
    let meta = GridMeta::new(7, 5, 0.05, Pose2::new(-1.25, 2.5, 0.1));
    let cells = (0..35)
        .map(|i| match (i * 7 + i / 3) % 5 {
            0 | 1 => Cell::Free,
            2 => Cell::Occupied,
            _ => Cell::Unknown,
        })
        .collect();
    Grid::from_vec(meta, cells).unwrap()
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

fn yaml(image: &str, extra: &str) -> String {
    format!(
        "image: {image}\nresolution: 0.1\norigin: [2.0, 3.0, 1.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
}

#[test]
fn pgm_round_trip_keeps_cells_metadata_and_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let grid = sample_grid();
    let y = dir.path().join("maps/m.yaml");
    let image = save_map(&y, &grid, &SaveOptions::default()).unwrap();
    assert_eq!(image, dir.path().join("maps/m.pgm"));

    let map = load_map(&y).unwrap();
    assert_eq!(map.to_trinary(), grid);
    assert_eq!(map.meta, *grid.meta());
    assert_eq!(
        map.thresholds,
        Thresholds {
            occupied: 0.65,
            free: 0.196
        }
    );
    assert_eq!((map.mode, map.negate), (MapMode::Trinary, false));
    assert_eq!(map.image_path, image);

    // The file is map_saver's: P5 header with the resolution comment, palette 254/0/205, top row first.
    let bytes = std::fs::read(&image).unwrap();
    let header = b"P5\n# CREATOR: ganslam (map_saver format) 0.050 m/pix\n7 5\n255\n";
    assert!(
        bytes.starts_with(header),
        "{:?}",
        String::from_utf8_lossy(&bytes[..60])
    );
    let raster = &bytes[header.len()..];
    assert_eq!(raster.len(), 35);
    let top_row: Vec<u8> = (0..7).map(|x| grid.get(x, 4).unwrap().to_pgm()).collect();
    assert_eq!(&raster[..7], &top_row[..]);
    // OccupancyGrid values are Nav2's −1 / 0 / 100.
    assert_eq!(
        map.occupancy.get(0, 0),
        Some(&grid.get(0, 0).unwrap().to_occupancy())
    );
    // The YAML names the image relative to itself.
    let text = std::fs::read_to_string(&y).unwrap();
    assert!(
        text.contains("image: \"m.pgm\"") && text.contains("free_thresh: 0.196"),
        "{text}"
    );
}

#[test]
fn png_round_trip_in_a_subfolder() {
    let dir = tempfile::tempdir().unwrap();
    let grid = sample_grid();
    let y = dir.path().join("m.yaml");
    let image = save_map(&y, &grid, &SaveOptions::with_image("img/m.png")).unwrap();
    assert_eq!(image, dir.path().join("img/m.png"));
    let decoded = image::open(&image).unwrap();
    assert_eq!(decoded.color(), image::ColorType::L8);
    let map = load_map(&y).unwrap();
    assert_eq!(map.to_trinary(), grid);
    assert_eq!(map.meta, *grid.meta());
}

#[test]
fn unsupported_image_extension_is_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let y = dir.path().join("m.yaml");
    let e = save_map(&y, &sample_grid(), &SaveOptions::with_image("m.bmp")).unwrap_err();
    assert!(
        e.to_string().contains("m.bmp") && e.to_string().contains(".pgm or .png"),
        "{e}"
    );
    assert!(!y.exists());
}

#[test]
fn negate_swaps_free_and_occupied() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir.path().join("n.pgm"), b"P2\n3 1\n255\n0 254 205\n");
    let y = dir.path().join("n.yaml");
    write(
        &y,
        yaml("n.pgm", "")
            .replace("negate: 0", "negate: 1")
            .as_bytes(),
    );
    let map = load_map(&y).unwrap();
    // negate: occ = shade. 0 → 0 free; 254 → 0.996 occupied; 205 → 0.804 occupied.
    assert_eq!(map.occupancy.data(), &[0, 100, 100]);
    write(&y, yaml("n.pgm", "").as_bytes());
    assert_eq!(load_map(&y).unwrap().occupancy.data(), &[100, 0, -1]);
}

#[test]
fn scale_mode_interpolates_between_thresholds_and_alpha_is_unknown() {
    let dir = tempfile::tempdir().unwrap();
    // Grey+alpha PNG, one row: (grey, alpha).
    let px: &[(u8, u8)] = &[
        (255, 255),
        (0, 255),
        (128, 255),
        (200, 255),
        (100, 255),
        (128, 0),
    ];
    let mut la = Vec::new();
    for &(g, a) in px {
        la.extend_from_slice(&[g, a]);
    }
    let img = image::GrayAlphaImage::from_raw(px.len() as u32, 1, la).unwrap();
    img.save(dir.path().join("s.png")).unwrap();
    let y = dir.path().join("s.yaml");
    write(&y, yaml("s.png", "mode: SCALE\n").as_bytes());
    let map = load_map(&y).unwrap();
    assert_eq!(map.mode, MapMode::Scale);
    // occ = 1 − g/255; rint((occ − 0.196)/(0.65 − 0.196)·100): 128 → 66.53 → 67, 200 → 4.34 → 4,
    // 100 → 90.71 → 91; the transparent pixel is unknown.
    assert_eq!(map.occupancy.data(), &[0, 100, 67, 4, 91, -1]);
    assert!(map.image_occ.data()[5].is_nan());
    // Trinary reads the same file with alpha averaged in (Nav2): 128 opaque → (384 + 255)/4 =
    // 159.75 → occ 0.373 → unknown; 200 opaque → 213.75 → occ 0.162 → free; 100 opaque → 138.75 →
    // occ 0.456 → unknown; 128 transparent → 96 → occ 0.624 → unknown.
    write(&y, yaml("s.png", "").as_bytes());
    let t = load_map(&y).unwrap();
    assert_eq!(t.occupancy.data(), &[0, 100, -1, 0, -1, -1]);
    assert_eq!(
        t.to_trinary().data(),
        &[
            Cell::Free,
            Cell::Occupied,
            Cell::Unknown,
            Cell::Free,
            Cell::Unknown,
            Cell::Unknown
        ]
    );
}

#[test]
fn raw_mode_keeps_values_up_to_100() {
    let dir = tempfile::tempdir().unwrap();
    write(
        &dir.path().join("r.pgm"),
        b"P5\n5 1\n255\n\x00\x32\x64\x65\xff",
    );
    let y = dir.path().join("r.yaml");
    write(&y, yaml("r.pgm", "mode: Raw\n").as_bytes());
    let map = load_map(&y).unwrap();
    assert_eq!(map.occupancy.data(), &[0, 50, 100, -1, -1]);
    let p = map.to_prob();
    assert_eq!(&p.data()[..3], &[0.0, 0.5, 1.0]);
    assert!(p.data()[3].is_nan());
}

#[test]
fn rgb_shade_is_the_channel_mean_and_rows_are_flipped() {
    let dir = tempfile::tempdir().unwrap();
    // 2×2 RGB: top row red (shade 1/3 → occ 0.667 → occupied), yellow (occ 0.333 → unknown);
    // bottom row white (free), black (occupied).
    let img = image::RgbImage::from_raw(2, 2, vec![255, 0, 0, 255, 255, 0, 255, 255, 255, 0, 0, 0])
        .unwrap();
    img.save(dir.path().join("c.png")).unwrap();
    let map = load_image_as_map(dir.path().join("c.png"), &MapParams::new(0.5)).unwrap();
    assert_eq!(map.meta, GridMeta::new(2, 2, 0.5, Pose2::default()));
    // Grid row 0 is the image's bottom row.
    assert_eq!(map.occupancy.data(), &[0, 100, 100, -1]);
}

#[test]
fn prob_map_round_trip_through_scale_mode() {
    let dir = tempfile::tempdir().unwrap();
    let meta = GridMeta::new(4, 2, 0.1, Pose2::new(1.0, 2.0, 0.0));
    let probs = vec![0.0, 0.1, 0.3, 0.5, 0.64, 0.9, 1.0, f32::NAN];
    let grid = Grid::from_vec(meta, probs.clone()).unwrap();
    let y = dir.path().join("p.yaml");
    let image = save_prob_map(&y, &grid, &SaveOptions::default()).unwrap();
    assert_eq!(image.extension().unwrap(), "png");
    let map = load_map(&y).unwrap();
    assert_eq!(map.mode, MapMode::Scale);
    assert_eq!(map.meta, meta);
    for (i, (&got, &want)) in map.image_occ.data().iter().zip(&probs).enumerate() {
        if want.is_nan() {
            assert!(got.is_nan(), "cell {i}");
        } else {
            assert!(
                (got - want).abs() <= 1.0 / 510.0 + 1e-6,
                "cell {i}: {got} vs {want}"
            );
        }
    }
    // Classes agree with thresholding the probabilities directly.
    assert_eq!(map.to_trinary(), grid.to_trinary(&Thresholds::default()));
    let e = save_prob_map(&y, &grid, &SaveOptions::with_image("p.pgm")).unwrap_err();
    assert!(e.to_string().contains(".png"), "{e}");
}

#[test]
fn preview_png_has_map_colours_and_overlay() {
    let dir = tempfile::tempdir().unwrap();
    let grid = sample_grid();
    let p = dir.path().join("prev/p.png");
    let (x, y) = grid.meta().cell_center(3, 2);
    write_png_preview(
        &p,
        &grid,
        &[Overlay::Points {
            points: vec![(x, y)],
            color: [0, 0, 255],
            radius: 0,
        }],
    )
    .unwrap();
    let img = image::open(&p).unwrap().to_rgb8();
    assert_eq!(img.get_pixel(3, 5 - 1 - 2).0, [0, 0, 255]);
    let expect = |c: Cell| match c {
        Cell::Free => [255; 3],
        Cell::Occupied => [0; 3],
        Cell::Unknown => [205; 3],
    };
    assert_eq!(img.get_pixel(0, 0).0, expect(*grid.get(0, 4).unwrap()));
}

// ---- bad input: each error names the file and, for YAML, the key ----

fn err(dir: &Path, yaml_text: &str) -> (MapIoError, String) {
    let y = dir.join("bad.yaml");
    write(&y, yaml_text.as_bytes());
    let e = load_map(&y).unwrap_err();
    let s = e.to_string();
    assert!(s.contains("bad"), "error does not name the file: {s}");
    (e, s)
}

fn with_image(dir: &Path) {
    write(&dir.join("ok.pgm"), b"P5\n1 1\n255\n\xfe");
}

#[test]
fn missing_image_names_yaml_and_image() {
    let dir = tempfile::tempdir().unwrap();
    let (e, s) = err(dir.path(), &yaml("nowhere.pgm", ""));
    assert!(matches!(e, MapIoError::MissingImage { .. }), "{e:?}");
    assert!(s.contains("nowhere.pgm") && s.contains("`image`"), "{s}");
}

#[test]
fn missing_key_is_named() {
    let dir = tempfile::tempdir().unwrap();
    with_image(dir.path());
    let (_, s) = err(
        dir.path(),
        &yaml("ok.pgm", "").replace("resolution: 0.1\n", ""),
    );
    assert!(s.contains("`resolution`") && s.contains("missing"), "{s}");
    let (_, s) = err(dir.path(), &yaml("ok.pgm", "").replace("negate: 0\n", ""));
    assert!(s.contains("`negate`"), "{s}");
}

#[test]
fn bad_origin_is_named_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    with_image(dir.path());
    let (_, s) = err(
        dir.path(),
        &yaml("ok.pgm", "").replace("[2.0, 3.0, 1.0]", "[2.0, 3.0, 1.0, 4.0]"),
    );
    assert!(
        s.contains("bad.yaml line 3") && s.contains("`origin`") && s.contains("exactly 3"),
        "{s}"
    );
    let (_, s) = err(
        dir.path(),
        &yaml("ok.pgm", "").replace("[2.0, 3.0, 1.0]", "[2.0, abc, 1.0]"),
    );
    assert!(s.contains("`origin`") && s.contains("abc"), "{s}");
}

#[test]
fn bad_mode_and_bad_numbers_are_named() {
    let dir = tempfile::tempdir().unwrap();
    with_image(dir.path());
    let (_, s) = err(dir.path(), &yaml("ok.pgm", "mode: fancy\n"));
    assert!(
        s.contains("`mode`") && s.contains("fancy") && s.contains("trinary, scale or raw"),
        "{s}"
    );
    let (_, s) = err(dir.path(), &yaml("ok.pgm", "").replace("0.1", "-0.1"));
    assert!(s.contains("`resolution`") && s.contains("> 0"), "{s}");
    let (_, s) = err(
        dir.path(),
        &yaml("ok.pgm", "").replace("free_thresh: 0.196", "free_thresh: 0.9"),
    );
    assert!(s.contains("`free_thresh`"), "{s}");
    let (_, s) = err(
        dir.path(),
        &yaml("ok.pgm", "").replace("negate: 0", "negate: maybe"),
    );
    assert!(s.contains("`negate`") && s.contains("maybe"), "{s}");
}

#[test]
fn truncated_pgm_names_the_image() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir.path().join("cut.pgm"), b"P5\n10 10\n255\n\xfe\xfe\xfe");
    let (e, s) = err(dir.path(), &yaml("cut.pgm", ""));
    assert!(matches!(e, MapIoError::Image { .. }), "{e:?}");
    assert!(
        s.contains("cut.pgm") && s.contains("truncated") && s.contains("needs 100 bytes"),
        "{s}"
    );
}

#[test]
fn corrupt_png_and_yaml_syntax_and_missing_yaml() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir.path().join("junk.png"), b"\x89PNG\r\n\x1a\nnot really");
    let (_, s) = err(dir.path(), &yaml("junk.png", ""));
    assert!(s.contains("junk.png") && s.contains("cannot decode"), "{s}");
    let (e, _) = err(dir.path(), "image: [unclosed\n");
    assert!(matches!(e, MapIoError::YamlSyntax { .. }), "{e:?}");
    let e = load_map(dir.path().join("absent.yaml")).unwrap_err();
    assert!(e.to_string().contains("absent.yaml"), "{e}");
}
