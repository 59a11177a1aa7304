//! The true free-space polygon of a generated sample: the HouseExpo plan's polygon moved into
//! the sample's frame and cut to its window, stored as GeoJSON beside the sample's images.
use std::path::Path;

use geo::{Area, BooleanOps, Coord, LineString, MultiPolygon, Orient, Polygon, orient::Direction};
use ogm::Pose2;
use serde_json::{Value, json};

use crate::VectorError;

/// A sample's truth: free space (window frame, metres), the window `[x0, y0, x1, y1]`, and how
/// many of the plan's labelled rooms lie mostly inside the window.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    pub free: MultiPolygon<f64>,
    pub window: [f64; 4],
    pub rooms: Option<usize>,
    /// Metres per cell of the sample image the truth belongs to.
    pub resolution: Option<f64>,
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Polygon<f64> {
    let c = |x, y| Coord { x, y };
    Polygon::new(
        LineString::new(vec![c(x0, y0), c(x1, y0), c(x1, y1), c(x0, y1), c(x0, y0)]),
        vec![],
    )
}

fn moved(pts: &[[f64; 2]], window_from_world: &Pose2) -> Polygon<f64> {
    let mut cs: Vec<Coord<f64>> = pts
        .iter()
        .map(|p| {
            let (x, y) = window_from_world.transform(p[0], p[1]);
            Coord { x, y }
        })
        .collect();
    if let Some(&f) = cs.first() {
        cs.push(f);
    }
    Polygon::new(LineString::new(cs), vec![]).orient(Direction::Default)
}

/// The plan polygon `verts` (world metres) in the frame of a `width_m × height_m` window whose
/// lower-left corner is `world_from_window`, cut to the window. `room_boxes` (`[x1, y1, x2, y2]`
/// in world metres) count as inside when at least half of a box's area is.
pub fn in_window(
    verts: &[[f64; 2]],
    room_boxes: &[[f64; 4]],
    world_from_window: &Pose2,
    width_m: f64,
    height_m: f64,
) -> Truth {
    let window_from_world = world_from_window.inverse();
    let win = rect(0.0, 0.0, width_m, height_m);
    let free = moved(verts, &window_from_world).intersection(&win);
    let rooms = room_boxes
        .iter()
        .filter(|b| {
            let corners = [[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]];
            let p = moved(&corners, &window_from_world);
            let a = p.unsigned_area();
            a > 0.0 && p.intersection(&win).unsigned_area() >= 0.5 * a
        })
        .count();
    Truth {
        free,
        window: [0.0, 0.0, width_m, height_m],
        rooms: Some(rooms),
        resolution: None,
    }
}

fn ring_json(ls: &LineString<f64>) -> Value {
    Value::Array(
        ls.coords()
            .map(|c| json!([(c.x * 1e6).round() / 1e6, (c.y * 1e6).round() / 1e6]))
            .collect(),
    )
}

/// GeoJSON of a truth: one `free` MultiPolygon feature and one `window` Polygon feature.
/// `resolution`: metres per cell of the sample's image (load it at that to share the frame).
pub fn to_geojson(t: &Truth, plan_id: &str, resolution: f64) -> String {
    let polys: Vec<Value> = t
        .free
        .0
        .iter()
        .map(|p| {
            let mut rings = vec![ring_json(p.exterior())];
            rings.extend(p.interiors().iter().map(ring_json));
            Value::Array(rings)
        })
        .collect();
    let [x0, y0, x1, y1] = t.window;
    let v = json!({
        "type": "FeatureCollection",
        "crs_note": "sample frame, metres (x right, y up, origin at the image's lower-left corner)",
        "plan": plan_id,
        "resolution": resolution,
        "rooms_in_window": t.rooms,
        "features": [
            {"type": "Feature", "properties": {"layer": "free"},
             "geometry": {"type": "MultiPolygon", "coordinates": polys}},
            {"type": "Feature", "properties": {"layer": "window"},
             "geometry": {"type": "Polygon", "coordinates": [ring_json(rect(x0, y0, x1, y1).exterior())]}},
        ],
    });
    let mut s = serde_json::to_string_pretty(&v).unwrap_or_default();
    s.push('\n');
    s
}

fn bad(path: &Path, msg: impl Into<String>) -> VectorError {
    VectorError::Truth {
        path: path.to_path_buf(),
        msg: msg.into(),
    }
}

fn parse_ring(v: &Value, path: &Path, key: &str) -> Result<LineString<f64>, VectorError> {
    let pts = v.as_array().ok_or_else(|| {
        bad(
            path,
            format!("{key}: expected an array of [x, y] positions"),
        )
    })?;
    let mut cs = Vec::with_capacity(pts.len());
    for (i, p) in pts.iter().enumerate() {
        let xy = p.as_array().filter(|a| a.len() >= 2);
        let (x, y) = match xy.map(|a| (a[0].as_f64(), a[1].as_f64())) {
            Some((Some(x), Some(y))) if x.is_finite() && y.is_finite() => (x, y),
            _ => {
                return Err(bad(
                    path,
                    format!("{key}[{i}]: expected [x, y] with finite numbers"),
                ));
            }
        };
        cs.push(Coord { x, y });
    }
    if cs.len() < 4 || cs.first() != cs.last() {
        return Err(bad(
            path,
            format!("{key}: expected a closed ring of at least 4 positions"),
        ));
    }
    Ok(LineString::new(cs))
}

fn parse_polygon(v: &Value, path: &Path, key: &str) -> Result<Polygon<f64>, VectorError> {
    let rings = v
        .as_array()
        .filter(|r| !r.is_empty())
        .ok_or_else(|| bad(path, format!("{key}: expected a non-empty array of rings")))?;
    let mut it = rings
        .iter()
        .enumerate()
        .map(|(i, r)| parse_ring(r, path, &format!("{key}[{i}]")));
    let outer = it
        .next()
        .transpose()?
        .ok_or_else(|| bad(path, format!("{key}: no outer ring")))?;
    let holes = it.collect::<Result<Vec<_>, _>>()?;
    Ok(Polygon::new(outer, holes))
}

/// Read a truth written by [`to_geojson`].
pub fn read(path: &Path) -> Result<Truth, VectorError> {
    let text = std::fs::read_to_string(path).map_err(|source| VectorError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let v: Value = serde_json::from_str(&text)
        .map_err(|e| bad(path, format!("not JSON: line {}: {e}", e.line())))?;
    let features = v["features"]
        .as_array()
        .ok_or_else(|| bad(path, "key features: expected an array"))?;
    let layer = |name: &str| {
        features
            .iter()
            .find(|f| f["properties"]["layer"] == name)
            .ok_or_else(|| bad(path, format!("no feature with layer {name:?}")))
    };
    let free_polys = layer("free")?["geometry"]["coordinates"]
        .as_array()
        .ok_or_else(|| bad(path, "free: expected MultiPolygon coordinates"))?
        .iter()
        .enumerate()
        .map(|(i, p)| parse_polygon(p, path, &format!("free.coordinates[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    let win = parse_polygon(
        &layer("window")?["geometry"]["coordinates"],
        path,
        "window.coordinates",
    )?;
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in win.exterior().coords() {
        (x0, y0, x1, y1) = (x0.min(c.x), y0.min(c.y), x1.max(c.x), y1.max(c.y));
    }
    Ok(Truth {
        free: MultiPolygon::new(free_polys),
        window: [x0, y0, x1, y1],
        rooms: v["rooms_in_window"].as_u64().map(|n| n as usize),
        resolution: v["resolution"]
            .as_f64()
            .filter(|r| r.is_finite() && *r > 0.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_polygon_moves_into_a_rotated_window_and_is_cut_to_it() {
        // A 4 × 2 m room; the window's lower-left corner sits at the room's centre (2, 1),
        // turned a quarter: window x runs along world y, window y along world −x.
        let verts = [[0.0, 0.0], [0.0, 2.0], [4.0, 2.0], [4.0, 0.0]]; // clockwise, as HouseExpo
        let boxes = [[0.0, 0.0, 4.0, 2.0], [2.5, 0.0, 4.0, 1.0]];
        let pose = Pose2::new(2.0, 1.0, std::f64::consts::FRAC_PI_2);
        let t = in_window(&verts, &boxes, &pose, 10.0, 10.0);
        // World x ≤ 2 → window y ≥ 0; world y ≥ 1 → window x ≥ 0: the quarter x∈[0,2]·y∈[1,2]
        // of the room is inside, i.e. window [0, 1] × [0, 2].
        assert!((t.free.unsigned_area() - 2.0).abs() < 1e-9);
        let (x1, y1) = t.free.0[0]
            .exterior()
            .coords()
            .fold((0.0f64, 0.0f64), |(a, b), c| (a.max(c.x), b.max(c.y)));
        assert!((x1 - 1.0).abs() < 1e-9 && (y1 - 2.0).abs() < 1e-9);
        // Outer ring counter-clockwise.
        assert!(t.free.0[0].exterior().coords().count() >= 4);
        assert!(geo::Area::signed_area(&t.free.0[0]) > 0.0);
        // The big box is a quarter inside (not counted), the small one not at all.
        assert_eq!(t.rooms, Some(0));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.geojson");
        std::fs::write(&p, to_geojson(&t, "plan", 0.05)).unwrap();
        let back = read(&p).unwrap();
        assert!((back.free.unsigned_area() - 2.0).abs() < 1e-6);
        assert_eq!(back.window, [0.0, 0.0, 10.0, 10.0]);
        assert_eq!(back.resolution, Some(0.05));
    }

    #[test]
    fn unreadable_truth_names_the_file_and_key() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.geojson");
        std::fs::write(&p, r#"{"features": [{"properties": {"layer": "free"}, "geometry": {"coordinates": [[[[0, 0], [1, 0]]]]}}]}"#).unwrap();
        let e = read(&p).unwrap_err().to_string();
        assert!(
            e.contains("bad.geojson") && e.contains("closed ring"),
            "{e}"
        );
    }
}
