//! Known polygons rastered at 5 cm come back as their vertices, within half a cell.
mod common;

use common::*;
use floorplan::{VectorOptions, VectorPlan, vectorize};

fn plan_of(outer: &[[f64; 2]], holes: &[Vec<[f64; 2]>], w: usize, h: usize) -> VectorPlan {
    let grid = raster(&polygon(outer, holes), w, h, origin());
    vectorize(&grid, "test raster", &VectorOptions::default()).unwrap()
}

fn vertices(plan: &VectorPlan) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    for p in &plan.free {
        for ring in std::iter::once(p.exterior()).chain(p.interiors()) {
            let n = ring.0.len() - 1;
            out.extend(ring.0[..n].iter().map(|c| [c.x, c.y]));
        }
    }
    out
}

/// Every true vertex has a vertex within half a cell in x and in y (how far the raster can move
/// an edge), and there are no others.
fn assert_vertices(plan: &VectorPlan, truth: &[[f64; 2]]) {
    let got = vertices(plan);
    assert_eq!(
        got.len(),
        truth.len(),
        "vertices {got:?}\nexpected {truth:?}"
    );
    for t in truth {
        let best = got
            .iter()
            .map(|g| (g[0] - t[0]).abs().max((g[1] - t[1]).abs()))
            .fold(f64::MAX, f64::min);
        assert!(
            best <= 0.5 * RES,
            "vertex {t:?}: nearest at {best:.4} m; got {got:?}"
        );
    }
}

#[test]
fn rectangle_gives_back_its_four_corners() {
    let rect = [[0.02, 0.03], [4.21, 0.03], [4.21, 3.07], [0.02, 3.07]];
    let plan = plan_of(&rect, &[], 110, 90);
    assert_vertices(&plan, &rect);
    assert_eq!(plan.walls.len(), 4);
    assert_eq!(plan.rooms.len(), 1);
    assert!((plan.rooms[0].area_m2 - 4.19 * 3.04).abs() < 0.2);
}

#[test]
fn l_shape_gives_back_its_six_corners() {
    let l = [
        [0.0, 0.0],
        [5.0, 0.0],
        [5.0, 2.0],
        [2.0, 2.0],
        [2.0, 4.5],
        [0.0, 4.5],
    ];
    let plan = plan_of(&l, &[], 125, 110);
    assert_vertices(&plan, &l);
}

#[test]
fn room_with_a_door_gives_two_rooms_and_the_door() {
    let poly = room_with_door();
    let plan = plan_of(&poly, &[], 180, 100);
    assert_vertices(&plan, &poly);
    assert_eq!(plan.rooms.len(), 2, "rooms {:?}", plan.rooms);
    assert_eq!(plan.doors.len(), 1, "doors {:?}", plan.doors);
    let d = plan.doors[0];
    let mid = [(d.a[0] + d.b[0]) / 2.0, (d.a[1] + d.b[1]) / 2.0];
    assert!((d.width() - 0.8).abs() <= 0.1, "door width {}", d.width());
    assert!(
        (mid[0] - 4.0).abs() <= 0.1 && (mid[1] - 1.9).abs() <= 0.1,
        "door at {mid:?}"
    );
    // The doorway is open, so both of its sides (the wall's end faces) are walls but the
    // doorway itself is not.
    assert!(plan.walls.iter().all(|w| {
        let m = [(w.a[0] + w.b[0]) / 2.0, (w.a[1] + w.b[1]) / 2.0];
        !((m[0] - 4.0).abs() < 0.04 && (1.55..2.25).contains(&m[1]))
    }));
}

#[test]
fn plan_rotated_30_degrees_keeps_its_angles() {
    let l = [
        [0.0, 0.0],
        [5.0, 0.0],
        [5.0, 2.0],
        [2.0, 2.0],
        [2.0, 4.5],
        [0.0, 4.5],
    ];
    let rot: Vec<[f64; 2]> = rotated(&l, 30f64.to_radians(), [2.5, 2.25])
        .iter()
        .map(|p| [p[0] + 1.0, p[1] + 1.0])
        .collect();
    let plan = plan_of(&rot, &[], 150, 150);
    assert_vertices(&plan, &rot);
    for w in &plan.walls {
        let a = (w.b[1] - w.a[1])
            .atan2(w.b[0] - w.a[0])
            .to_degrees()
            .rem_euclid(90.0);
        assert!((a - 30.0).abs() < 0.5, "wall at {a}° {w:?}");
    }
}

#[test]
fn pillar_is_a_hole() {
    let rect = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]];
    let pillar = vec![[1.5, 1.0], [1.5, 1.4], [1.9, 1.4], [1.9, 1.0]];
    let plan = plan_of(&rect, std::slice::from_ref(&pillar), 100, 80);
    assert_eq!(plan.free.len(), 1);
    assert_eq!(plan.free[0].interiors().len(), 1);
    let mut truth = rect.to_vec();
    truth.extend(pillar);
    assert_vertices(&plan, &truth);
}
