//! The written files read back: GeoJSON rings closed and counter-clockwise outside, the SVG's
//! layers and lines, the DXF's layers and entities; bad maps give a clear error and no files.
mod common;

use common::*;
use floorplan::{VectorError, VectorOptions, VectorPlan, export, vectorize, vectorize_to_dir};
use ogm::io::{SaveOptions, save_map};
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};

fn door_plan() -> VectorPlan {
    let pillar = vec![[1.5, 1.0], [1.5, 1.4], [1.9, 1.4], [1.9, 1.0]];
    let grid = raster(&polygon(&room_with_door(), &[pillar]), 180, 100, origin());
    vectorize(&grid, "test raster", &VectorOptions::default()).unwrap()
}

fn shoelace(ring: &[serde_json::Value]) -> f64 {
    let p: Vec<(f64, f64)> = ring
        .iter()
        .map(|c| (c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
        .collect();
    p.windows(2)
        .map(|w| w[0].0 * w[1].1 - w[1].0 * w[0].1)
        .sum::<f64>()
        / 2.0
}

#[test]
fn geojson_rings_are_closed_and_outer_rings_counter_clockwise() {
    let plan = door_plan();
    let v: serde_json::Value = serde_json::from_str(&export::geojson::to_string(&plan)).unwrap();
    assert_eq!(v["type"], "FeatureCollection");
    let features = v["features"].as_array().unwrap();
    let count = |layer: &str| {
        features
            .iter()
            .filter(|f| f["properties"]["layer"] == layer)
            .count()
    };
    assert_eq!(count("free"), 1);
    assert_eq!(count("room"), 2);
    assert_eq!(count("wall"), plan.walls.len());
    assert_eq!(count("door"), 1);
    let mut holes = 0;
    for f in features {
        let g = &f["geometry"];
        match g["type"].as_str().unwrap() {
            "Polygon" => {
                for (k, ring) in g["coordinates"].as_array().unwrap().iter().enumerate() {
                    let ring = ring.as_array().unwrap();
                    assert!(ring.len() >= 4);
                    assert_eq!(ring.first(), ring.last(), "ring not closed");
                    let a = shoelace(ring);
                    if k == 0 {
                        assert!(a > 0.0, "outer ring clockwise ({a})");
                    } else {
                        assert!(a < 0.0, "hole counter-clockwise ({a})");
                        holes += 1;
                    }
                }
            }
            "LineString" => assert_eq!(g["coordinates"].as_array().unwrap().len(), 2),
            other => panic!("unexpected geometry {other}"),
        }
    }
    assert_eq!(holes, 1, "the pillar");
    let room_area: f64 = features
        .iter()
        .filter(|f| f["properties"]["layer"] == "room")
        .map(|f| f["properties"]["area_m2"].as_f64().unwrap())
        .sum();
    assert!(
        (room_area - (32.0 - 0.1 * 3.2)).abs() < 1.0,
        "rooms {room_area} m²"
    );
}

#[test]
fn svg_reads_back_with_its_layers_and_wall_lines() {
    let plan = door_plan();
    let text = export::svg::to_string(&plan);
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.attribute("width"), Some("9000.0mm"));
    let layer = |id: &str| {
        root.children()
            .find(|n| n.attribute("id") == Some(id))
            .unwrap_or_else(|| panic!("no layer {id}"))
    };
    let lines: Vec<_> = layer("walls")
        .children()
        .filter(|n| n.has_tag_name("line"))
        .collect();
    assert_eq!(lines.len(), plan.walls.len());
    // First wall back in metres: x = x0 + X/1000, y = y1 − Y/1000.
    let [x0, _, _, y1] = export::svg::extent(&plan);
    let num = |n: &roxmltree::Node, a: &str| n.attribute(a).unwrap().parse::<f64>().unwrap();
    let w = plan.walls[0];
    assert!((x0 + num(&lines[0], "x1") / 1000.0 - w.a[0]).abs() < 1e-3);
    assert!((y1 - num(&lines[0], "y1") / 1000.0 - w.a[1]).abs() < 1e-3);
    assert_eq!(
        layer("rooms")
            .children()
            .filter(|n| n.has_tag_name("path"))
            .count(),
        2
    );
    assert_eq!(
        layer("doors")
            .children()
            .filter(|n| n.has_tag_name("line"))
            .count(),
        1
    );
}

/// (code, value) pairs of an ASCII DXF.
fn dxf_pairs(text: &str) -> Vec<(i32, String)> {
    let lines: Vec<&str> = text.lines().collect();
    lines
        .chunks(2)
        .map(|c| (c[0].trim().parse().unwrap(), c[1].to_string()))
        .collect()
}

#[test]
fn dxf_reads_back_with_layers_and_entities() {
    let plan = door_plan();
    let pairs = dxf_pairs(&export::dxf::to_string(&plan));
    assert_eq!(pairs.last().unwrap(), &(0, "EOF".to_string()));
    let acadver = pairs.iter().position(|p| p.1 == "$ACADVER").unwrap();
    assert_eq!(pairs[acadver + 1].1, "AC1009");
    let layers: Vec<&str> = pairs
        .windows(2)
        .filter(|w| w[0] == (0, "LAYER".into()) && w[1].0 == 2)
        .map(|w| w[1].1.as_str())
        .collect();
    assert_eq!(layers, ["0", "WALLS", "ROOMS", "DOORS"]);
    // Entities: each starts at a code-0 pair; its layer is the following code-8 pair.
    let start = pairs.iter().position(|p| p.1 == "ENTITIES").unwrap();
    let mut counts = std::collections::BTreeMap::new();
    let mut first_wall = None;
    for (k, p) in pairs[start..].iter().enumerate() {
        if p.0 == 0 && pairs.get(start + k + 1).is_some_and(|q| q.0 == 8) {
            let layer = pairs[start + k + 1].1.clone();
            *counts.entry((p.1.clone(), layer.clone())).or_insert(0) += 1;
            if p.1 == "LINE" && layer == "WALLS" && first_wall.is_none() {
                let x: f64 = pairs[start + k + 2].1.parse().unwrap();
                let y: f64 = pairs[start + k + 3].1.parse().unwrap();
                first_wall = Some([x, y]);
            }
        }
    }
    let n = |kind: &str, layer: &str| {
        counts
            .get(&(kind.to_string(), layer.to_string()))
            .copied()
            .unwrap_or(0)
    };
    assert_eq!(n("LINE", "WALLS"), plan.walls.len());
    assert_eq!(n("POLYLINE", "ROOMS"), 2);
    assert_eq!(n("SEQEND", "ROOMS"), 2);
    assert_eq!(n("LINE", "DOORS"), 1);
    let vertices = n("VERTEX", "ROOMS");
    let expected: usize = plan
        .rooms
        .iter()
        .map(|r| r.polygon.exterior().0.len() - 1)
        .sum();
    assert_eq!(vertices, expected);
    let fw = first_wall.unwrap();
    assert!((fw[0] - plan.walls[0].a[0]).abs() < 1e-5 && (fw[1] - plan.walls[0].a[1]).abs() < 1e-5);
}

fn map_of(cell: Cell, w: usize, h: usize, dir: &std::path::Path) -> std::path::PathBuf {
    let grid = TrinaryGrid::new(GridMeta::new(w, h, 0.05, Pose2::default()), cell);
    let yaml = dir.join("map.yaml");
    save_map(&yaml, &grid, &SaveOptions::default()).unwrap();
    yaml
}

#[test]
fn map_of_only_unknown_cells_gives_a_clear_error_and_no_files() {
    let dir = tempfile::tempdir().unwrap();
    for cell in [Cell::Unknown, Cell::Occupied] {
        let yaml = map_of(cell, 40, 30, dir.path());
        let out = dir.path().join("plan");
        let err = vectorize_to_dir(&yaml, 0.05, &out, &VectorOptions::default()).unwrap_err();
        assert!(matches!(err, VectorError::NoFreeSpace { .. }), "{err}");
        let msg = err.to_string();
        assert!(
            msg.contains("map.yaml") && msg.contains("no free space"),
            "{msg}"
        );
        assert!(!out.exists(), "{} was created", out.display());
    }
}

#[test]
fn empty_grid_and_missing_file_give_clear_errors() {
    let grid = TrinaryGrid::new(GridMeta::new(0, 0, 0.05, Pose2::default()), Cell::Free);
    let err = vectorize(&grid, "empty.yaml", &VectorOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("empty.yaml: the map has no cells"),
        "{err}"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("plan");
    let missing = dir.path().join("nope.yaml");
    let err = vectorize_to_dir(&missing, 0.05, &out, &VectorOptions::default()).unwrap_err();
    assert!(err.to_string().contains("nope.yaml"), "{err}");
    assert!(!out.exists());
}

#[test]
fn bad_option_is_named() {
    let grid = TrinaryGrid::new(GridMeta::new(4, 4, 0.05, Pose2::default()), Cell::Free);
    let opts = VectorOptions {
        snap_deg: f64::NAN,
        ..VectorOptions::default()
    };
    let err = vectorize(&grid, "m", &opts).unwrap_err();
    assert!(err.to_string().contains("snap_deg"), "{err}");
}
