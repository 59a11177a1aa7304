//! Registering a plan onto a map by a similarity transform: a known transform is recovered, a
//! mirrored plan too, and an unrelated plan is refused.
use ogm::align::{AlignError, AlignOptions, Similarity, align, warp_plan};
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};

/// Rows top-down are not needed: plans are drawn by rectangles in cell coordinates.
fn blank(w: usize, h: usize) -> TrinaryGrid {
    Grid::new(GridMeta::new(w, h, 0.05, Pose2::default()), Cell::Unknown)
}

fn fill(g: &mut TrinaryGrid, x0: usize, y0: usize, x1: usize, y1: usize, c: Cell) {
    for y in y0..=y1 {
        for x in x0..=x1 {
            g.set(x, y, c);
        }
    }
}

/// A room's walls: its border, inclusive.
fn room(g: &mut TrinaryGrid, x0: usize, y0: usize, x1: usize, y1: usize) {
    fill(g, x0, y0, x1, y1, Cell::Occupied);
    fill(g, x0 + 1, y0 + 1, x1 - 1, y1 - 1, Cell::Free);
}

/// An asymmetric office: a long hall, five rooms of different sizes and an L-shaped wing,
/// doors cut into the shared walls.
fn office() -> TrinaryGrid {
    let mut g = blank(130, 100);
    room(&mut g, 5, 5, 120, 40);
    room(&mut g, 5, 40, 40, 90);
    room(&mut g, 40, 40, 62, 75);
    room(&mut g, 62, 40, 100, 65);
    room(&mut g, 100, 40, 120, 60);
    room(&mut g, 20, 10, 45, 25);
    for (x0, y0, x1, y1) in [
        (15, 40, 22, 40),
        (48, 40, 54, 40),
        (75, 40, 82, 40),
        (105, 40, 110, 40),
        (30, 25, 36, 25),
    ] {
        fill(&mut g, x0, y0, x1, y1, Cell::Free);
    }
    g
}

/// A different building: a square grid of small equal rooms round a courtyard.
fn other_building() -> TrinaryGrid {
    let mut g = blank(130, 100);
    for i in 0..6 {
        for j in 0..4 {
            if (1..5).contains(&i) && (1..3).contains(&j) {
                continue;
            }
            room(&mut g, 5 + i * 20, 5 + j * 22, 25 + i * 20, 27 + j * 22);
        }
    }
    g
}

fn map_of(plan: &TrinaryGrid, t: &Similarity) -> TrinaryGrid {
    warp_plan(plan, &GridMeta::new(260, 220, 0.05, Pose2::default()), t)
}

/// Largest distance (map cells) between where two transforms put the plan's corners.
fn corner_error(a: &Similarity, b: &Similarity, plan: &TrinaryGrid) -> f64 {
    let (w, h) = (plan.width() as f64, plan.height() as f64);
    [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)]
        .iter()
        .map(|&p| {
            let (pa, pb) = (a.apply(p), b.apply(p));
            (pa.0 - pb.0).hypot(pa.1 - pb.1)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_known_similarity_is_recovered_within_a_cell_and_half_a_percent() {
    let plan = office();
    let truth = Similarity {
        scale: 1.37,
        rotation: 23f64.to_radians(),
        mirror: false,
        tx: 70.0,
        ty: 10.0,
    };
    let map = map_of(&plan, &truth);
    let a = align(&map, &plan, &AlignOptions::default()).unwrap();
    let t = a.map_from_plan;
    assert!(!t.mirror);
    assert!((t.scale / truth.scale - 1.0).abs() < 0.005, "{t:?}");
    let e = corner_error(&t, &truth, &plan);
    assert!(e < 1.0, "corners off by {e:.2} cells: {t:?}");
    assert!(a.fit > 0.95 && a.residual_cells < 0.5, "{a:?}");
}

#[test]
fn a_mirrored_plan_drawn_smaller_is_recovered() {
    let plan = office();
    // The plan drawn at 0.8 map cells per cell, flipped top to bottom.
    let truth = Similarity {
        scale: 0.8 * 1.6,
        rotation: std::f64::consts::PI,
        mirror: true,
        tx: 40.0,
        ty: 170.0,
    };
    let map = map_of(&plan, &truth);
    let a = align(&map, &plan, &AlignOptions::default()).unwrap();
    let t = a.map_from_plan;
    assert!(t.mirror, "{t:?}");
    assert!((t.scale / truth.scale - 1.0).abs() < 0.005, "{t:?}");
    assert!(corner_error(&t, &truth, &plan) < 1.0, "{t:?}");
}

#[test]
fn an_unrelated_plan_is_refused() {
    let truth = Similarity {
        scale: 1.37,
        rotation: 23f64.to_radians(),
        mirror: false,
        tx: 70.0,
        ty: 10.0,
    };
    let map = map_of(&office(), &truth);
    let err = align(&map, &other_building(), &AlignOptions::default()).unwrap_err();
    assert!(matches!(err, AlignError::NoFit { .. }), "{err:?}");
    assert!(err.to_string().contains("same building"), "{err}");
    // A map without walls cannot be registered at all.
    let empty = blank(50, 50);
    assert_eq!(
        align(&empty, &office(), &AlignOptions::default()),
        Err(AlignError::NoWalls("map"))
    );
}

fn load(name: &str, occupied: f64, free: f64) -> Option<TrinaryGrid> {
    let p = ogm::shared_data::path_or_skip(&format!("real/maps/{name}"), "real plan registration")?;
    let params = ogm::io::MapParams {
        thresholds: ogm::Thresholds { occupied, free },
        ..ogm::io::MapParams::new(0.05)
    };
    Some(
        ogm::io::load_image_as_map(&p, &params)
            .unwrap()
            .to_trinary(),
    )
}

#[test]
#[ignore = "slow (a minute in the test profile); run with --ignored"]
fn real_plans_register_onto_their_maps_and_not_onto_others() {
    let (Some(intel), Some(intel_plan), Some(lab), Some(lab_plan)) = (
        load("ipa_intel_map.png", 0.4, 0.05),
        load("ipa_lab_intel.png", 0.65, 0.196),
        load("ipa_lab_a.png", 0.65, 0.196),
        load("ipa_lab_a_scan.png", 0.65, 0.196),
    ) else {
        return;
    };
    let o = AlignOptions::default();
    // Both real plans are flipped against their maps; lab_a's is drawn at 1/0.78 the scale.
    let a = align(&intel, &intel_plan, &o).unwrap();
    eprintln!("intel: {a:?}");
    assert!(
        a.map_from_plan.mirror && (a.map_from_plan.scale - 0.85).abs() < 0.03,
        "{a:?}"
    );
    let a = align(&lab, &lab_plan, &o).unwrap();
    eprintln!("lab_a: {a:?}");
    assert!(
        a.map_from_plan.mirror && (a.map_from_plan.scale - 0.779).abs() < 0.01,
        "{a:?}"
    );
    assert!(a.residual_cells < 2.5, "{a:?}");
    for (what, map, plan) in [
        ("intel map, lab plan", &intel, &lab_plan),
        ("lab map, intel plan", &lab, &intel_plan),
    ] {
        let a = align(map, plan, &o);
        eprintln!("{what}: {a:?}");
        assert!(matches!(a, Err(AlignError::NoFit { .. })), "{what}: {a:?}");
    }
}
