use floorplan::score::{truth_corners, truth_walls};
use floorplan::truth::Truth;
use floorplan::{VectorOptions, vectorize};
use geo::{Coord, LineString, MultiPolygon, Orient, Polygon, orient::Direction};
use houseexpo::{Plan, RasterOptions, rasterize};
fn main() {
    let path = std::env::args().nth(1).unwrap();
    let plan = Plan::load(&path).unwrap();
    let grid = rasterize(
        &plan,
        &RasterOptions {
            border_cells: 4,
            ..RasterOptions::default()
        },
    )
    .unwrap();
    let mut cs: Vec<Coord<f64>> = plan
        .verts
        .iter()
        .map(|v| Coord { x: v[0], y: v[1] })
        .collect();
    cs.push(cs[0]);
    let t = Truth {
        free: MultiPolygon::new(vec![
            Polygon::new(LineString::new(cs), vec![]).orient(Direction::Default),
        ]),
        window: [-100.0, -100.0, 100.0, 100.0],
        rooms: None,
        resolution: None,
    };
    let v = vectorize(&grid, "x", &VectorOptions::houseexpo()).unwrap();
    let tc = truth_corners(&t);
    for c in &tc {
        let d = v
            .corners
            .iter()
            .map(|p| (p[0] - c[0]).hypot(p[1] - c[1]))
            .fold(f64::MAX, f64::min);
        if d > 0.1 {
            let near: Vec<String> = v
                .corners
                .iter()
                .filter(|p| (p[0] - c[0]).hypot(p[1] - c[1]) < 0.4)
                .map(|p| format!("({:.3},{:.3})", p[0], p[1]))
                .collect();
            let tn: Vec<String> = tc
                .iter()
                .filter(|p| (p[0] - c[0]).hypot(p[1] - c[1]) < 0.4)
                .map(|p| format!("({:.3},{:.3})", p[0], p[1]))
                .collect();
            println!("missed corner {c:?} nearest {d:.3}; pred near {near:?}; truth near {tn:?}");
        }
    }
    let tw = truth_walls(&t);
    println!(
        "{} truth walls, {} pred walls, {} truth corners {} pred",
        tw.len(),
        v.walls.len(),
        tc.len(),
        v.corners.len()
    );
    for w in tw.iter().take(40) {
        println!("T {:?} {:?} len {:.3}", w.a, w.b, w.length());
    }
    for w in v.walls.iter().take(40) {
        println!("P {:.3?} {:.3?} len {:.3}", w.a, w.b, w.length());
    }
}
