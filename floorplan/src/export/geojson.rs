//! GeoJSON (RFC 7946 geometry, map-frame metres, not WGS 84): free space and rooms as
//! Polygons (closed rings, outer counter-clockwise, holes clockwise), walls and doors as
//! LineStrings. Each feature's `layer` property says which.
use geo::{LineString, Polygon};
use serde_json::{Value, json};

use crate::VectorPlan;

fn ring(ls: &LineString<f64>) -> Value {
    Value::Array(
        ls.coords()
            .map(|c| json!([round(c.x), round(c.y)]))
            .collect(),
    )
}

/// Micrometre precision keeps the files small and the rings exactly closed.
fn round(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn polygon(p: &Polygon<f64>) -> Value {
    let mut rings = vec![ring(p.exterior())];
    rings.extend(p.interiors().iter().map(ring));
    json!({"type": "Polygon", "coordinates": rings})
}

fn line(a: [f64; 2], b: [f64; 2]) -> Value {
    json!({"type": "LineString", "coordinates": [[round(a[0]), round(a[1])], [round(b[0]), round(b[1])]]})
}

pub fn to_value(plan: &VectorPlan) -> Value {
    use geo::Area;
    let mut features = Vec::new();
    for p in &plan.free {
        features.push(json!({"type": "Feature", "geometry": polygon(p),
            "properties": {"layer": "free", "area_m2": round(p.unsigned_area())}}));
    }
    for r in &plan.rooms {
        features.push(json!({"type": "Feature", "geometry": polygon(&r.polygon),
            "properties": {"layer": "room", "id": r.id, "area_m2": round(r.area_m2)}}));
    }
    for w in &plan.walls {
        features.push(json!({"type": "Feature", "geometry": line(w.a, w.b),
            "properties": {"layer": "wall", "length_m": round(w.length())}}));
    }
    for d in &plan.doors {
        features.push(json!({"type": "Feature", "geometry": line(d.a, d.b),
            "properties": {"layer": "door", "width_m": round(d.width()), "rooms": [d.rooms.0, d.rooms.1]}}));
    }
    let m = &plan.meta;
    json!({
        "type": "FeatureCollection",
        "crs_note": "map frame, metres (x right, y up); not WGS 84",
        "map": {"width": m.width, "height": m.height, "resolution": m.resolution,
                "origin": [m.origin.x, m.origin.y, m.origin.yaw]},
        "features": features,
    })
}

pub fn to_string(plan: &VectorPlan) -> String {
    let mut s = serde_json::to_string_pretty(&to_value(plan)).unwrap_or_default();
    s.push('\n');
    s
}
