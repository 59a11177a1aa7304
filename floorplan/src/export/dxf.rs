//! ASCII DXF R12 (AC1009), units metres: layers WALLS (LINE per wall face), ROOMS (closed
//! POLYLINE per room, and a TEXT with its area), DOORS (LINE per opening). R12 is the version
//! every CAD tool still reads.
use std::fmt::Write;

use crate::VectorPlan;

const LAYERS: [(&str, u8); 3] = [("WALLS", 7), ("ROOMS", 5), ("DOORS", 30)];

fn pair(s: &mut String, code: u16, value: impl std::fmt::Display) {
    let _ = write!(s, "{code:>3}\n{value}\n");
}

fn num(v: f64) -> String {
    format!("{v:.6}")
}

fn header(s: &mut String, plan: &VectorPlan) {
    let [x0, y0, x1, y1] = super::svg::extent(plan);
    pair(s, 0, "SECTION");
    pair(s, 2, "HEADER");
    pair(s, 9, "$ACADVER");
    pair(s, 1, "AC1009");
    pair(s, 9, "$EXTMIN");
    pair(s, 10, num(x0));
    pair(s, 20, num(y0));
    pair(s, 30, num(0.0));
    pair(s, 9, "$EXTMAX");
    pair(s, 10, num(x1));
    pair(s, 20, num(y1));
    pair(s, 30, num(0.0));
    pair(s, 0, "ENDSEC");
}

fn tables(s: &mut String) {
    pair(s, 0, "SECTION");
    pair(s, 2, "TABLES");
    pair(s, 0, "TABLE");
    pair(s, 2, "LTYPE");
    pair(s, 70, 1);
    pair(s, 0, "LTYPE");
    pair(s, 2, "CONTINUOUS");
    pair(s, 70, 0);
    pair(s, 3, "Solid line");
    pair(s, 72, 65);
    pair(s, 73, 0);
    pair(s, 40, num(0.0));
    pair(s, 0, "ENDTAB");
    pair(s, 0, "TABLE");
    pair(s, 2, "LAYER");
    pair(s, 70, LAYERS.len() + 1);
    for (name, colour) in [("0", 7)].into_iter().chain(LAYERS) {
        pair(s, 0, "LAYER");
        pair(s, 2, name);
        pair(s, 70, 0);
        pair(s, 62, colour);
        pair(s, 6, "CONTINUOUS");
    }
    pair(s, 0, "ENDTAB");
    pair(s, 0, "ENDSEC");
}

fn line(s: &mut String, layer: &str, a: [f64; 2], b: [f64; 2]) {
    pair(s, 0, "LINE");
    pair(s, 8, layer);
    pair(s, 10, num(a[0]));
    pair(s, 20, num(a[1]));
    pair(s, 30, num(0.0));
    pair(s, 11, num(b[0]));
    pair(s, 21, num(b[1]));
    pair(s, 31, num(0.0));
}

fn polyline(s: &mut String, layer: &str, pts: &[[f64; 2]]) {
    pair(s, 0, "POLYLINE");
    pair(s, 8, layer);
    pair(s, 66, 1);
    pair(s, 10, num(0.0));
    pair(s, 20, num(0.0));
    pair(s, 30, num(0.0));
    pair(s, 70, 1);
    for p in pts {
        pair(s, 0, "VERTEX");
        pair(s, 8, layer);
        pair(s, 10, num(p[0]));
        pair(s, 20, num(p[1]));
        pair(s, 30, num(0.0));
    }
    pair(s, 0, "SEQEND");
    pair(s, 8, layer);
}

fn text(s: &mut String, layer: &str, at: [f64; 2], height: f64, value: &str) {
    pair(s, 0, "TEXT");
    pair(s, 8, layer);
    pair(s, 10, num(at[0]));
    pair(s, 20, num(at[1]));
    pair(s, 30, num(0.0));
    pair(s, 40, num(height));
    pair(s, 1, value);
}

pub fn to_string(plan: &VectorPlan) -> String {
    use geo::Centroid;
    let mut s = String::new();
    header(&mut s, plan);
    tables(&mut s);
    pair(&mut s, 0, "SECTION");
    pair(&mut s, 2, "ENTITIES");
    for w in &plan.walls {
        line(&mut s, "WALLS", w.a, w.b);
    }
    for r in &plan.rooms {
        let ext = r.polygon.exterior();
        // The closing vertex is implied by the closed flag (70 = 1).
        let n = ext.0.len().saturating_sub(1);
        let pts: Vec<[f64; 2]> = ext.0[..n].iter().map(|c| [c.x, c.y]).collect();
        polyline(&mut s, "ROOMS", &pts);
        if let Some(c) = r.polygon.centroid() {
            text(
                &mut s,
                "ROOMS",
                [c.x(), c.y()],
                0.2,
                &format!("room {} {:.2} m2", r.id, r.area_m2),
            );
        }
    }
    for d in &plan.doors {
        line(&mut s, "DOORS", d.a, d.b);
    }
    pair(&mut s, 0, "ENDSEC");
    pair(&mut s, 0, "EOF");
    s
}
