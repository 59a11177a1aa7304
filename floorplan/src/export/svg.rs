//! SVG in millimetres (1 map metre = 1000 user units = 1 mm on paper), y flipped to SVG's
//! downward axis, one `<g>` layer per kind (free, rooms, walls, doors; Inkscape reads them as
//! layers). Walls are pure black strokes so that a rendering can be checked against the map.
use std::fmt::Write;

use geo::{LineString, Polygon};

use crate::VectorPlan;

/// Stroke widths in millimetres.
const WALL_MM: f64 = 50.0;
const DOOR_MM: f64 = 40.0;

/// Room fills, cycled.
const ROOM_FILLS: [&str; 6] = [
    "#cfe3f6", "#f8e0c4", "#d5efd0", "#efd3ec", "#f6f1c2", "#d3eeee",
];

/// The map's extent in the map frame: (min x, min y, max x, max y) in metres.
pub fn extent(plan: &VectorPlan) -> [f64; 4] {
    let m = &plan.meta;
    let (w, h) = (
        m.width as f64 * m.resolution,
        m.height as f64 * m.resolution,
    );
    let mut e = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for (x, y) in [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)] {
        let (x, y) = m.origin.transform(x, y);
        e = [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y)];
    }
    e
}

struct Frame {
    x0: f64,
    y1: f64,
}

impl Frame {
    fn pt(&self, x: f64, y: f64) -> (f64, f64) {
        ((x - self.x0) * 1000.0, (self.y1 - y) * 1000.0)
    }

    fn path(&self, ls: &LineString<f64>, out: &mut String) {
        for (k, c) in ls.coords().enumerate() {
            let (x, y) = self.pt(c.x, c.y);
            let _ = write!(out, "{}{x:.1},{y:.1} ", if k == 0 { "M" } else { "L" });
        }
        out.push_str("Z ");
    }

    fn polygon(&self, p: &Polygon<f64>) -> String {
        let mut d = String::new();
        self.path(p.exterior(), &mut d);
        for r in p.interiors() {
            self.path(r, &mut d);
        }
        d
    }

    fn line(&self, a: [f64; 2], b: [f64; 2]) -> String {
        let (ax, ay) = self.pt(a[0], a[1]);
        let (bx, by) = self.pt(b[0], b[1]);
        format!(r#"<line x1="{ax:.1}" y1="{ay:.1}" x2="{bx:.1}" y2="{by:.1}"/>"#)
    }
}

pub fn to_string(plan: &VectorPlan) -> String {
    let [x0, y0, x1, y1] = extent(plan);
    let f = Frame { x0, y1 };
    let (wmm, hmm) = ((x1 - x0) * 1000.0, (y1 - y0) * 1000.0);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" width="{wmm:.1}mm" height="{hmm:.1}mm" viewBox="0 0 {wmm:.1} {hmm:.1}">"#
    );
    let _ = writeln!(
        s,
        r##"<rect id="background" width="{wmm:.1}" height="{hmm:.1}" fill="#ffffff"/>"##
    );
    let layer = |s: &mut String, id: &str, style: &str| {
        let _ = writeln!(
            s,
            r#"<g id="{id}" inkscape:groupmode="layer" inkscape:label="{id}" {style}>"#
        );
    };
    layer(
        &mut s,
        "free",
        r##"fill="#eeeeee" fill-rule="evenodd" stroke="none""##,
    );
    for p in &plan.free {
        let _ = writeln!(s, r#"<path d="{}"/>"#, f.polygon(p));
    }
    s.push_str("</g>\n");
    layer(&mut s, "rooms", r#"fill-rule="evenodd" stroke="none""#);
    for (k, r) in plan.rooms.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<path id="room-{}" fill="{}" d="{}"><title>room {} · {:.2} m²</title></path>"#,
            r.id,
            ROOM_FILLS[k % ROOM_FILLS.len()],
            f.polygon(&r.polygon),
            r.id,
            r.area_m2
        );
    }
    s.push_str("</g>\n");
    layer(
        &mut s,
        "walls",
        &format!(
            r##"stroke="#000000" stroke-width="{WALL_MM}" stroke-linecap="square" fill="none""##
        ),
    );
    for w in &plan.walls {
        let _ = writeln!(s, "{}", f.line(w.a, w.b));
    }
    s.push_str("</g>\n");
    layer(
        &mut s,
        "doors",
        &format!(
            r##"stroke="#e07000" stroke-width="{DOOR_MM}" stroke-dasharray="80 40" fill="none""##
        ),
    );
    for d in &plan.doors {
        let _ = writeln!(s, "{}", f.line(d.a, d.b));
    }
    s.push_str("</g>\n</svg>\n");
    s
}
