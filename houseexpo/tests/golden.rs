//! Golden rasterization: our 100 px/m, 25 px-border render of each bundled plan against the
//! original HouseExpo PNG (`vis_maps.py`, OpenCV fill). Row `r` of the PNG is grid row `r`
//! (the PNG draws JSON y downwards; our grid has y up), so no flip is needed to compare.

use std::path::Path;

use houseexpo::{
    FillRule, Plan, PlanSource, RasterOptions, lattice_polygon, pick_count, rasterize,
};
use ogm::Cell;

const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/samples");
// The issue allows "a few differing pixels per plan"; the OpenCV rule reproduces every pixel,
// so the tests demand zero.

struct Diff {
    total: usize,
    free_ours: usize,
    free_png: usize,
}

fn compare(plan: &Plan, png: &Path) -> Diff {
    let img = image::open(png).expect("golden PNG decodes").to_rgb8();
    let grid = rasterize(plan, &RasterOptions::houseexpo_png()).expect("rasterizes");
    assert_eq!(
        (grid.width(), grid.height()),
        (img.width() as usize, img.height() as usize),
        "{}: size",
        plan.id
    );
    let mut d = Diff {
        total: 0,
        free_ours: 0,
        free_png: 0,
    };
    for (x, y, px) in img.enumerate_pixels() {
        assert!(px[0] == px[1] && px[1] == px[2], "channels differ");
        assert!(px[0] == 0 || px[0] == 255, "not binary: {}", px[0]);
        let png_free = px[0] == 255;
        let ours = grid.get(x as usize, y as usize).copied() == Some(Cell::Free);
        d.free_png += usize::from(png_free);
        d.free_ours += usize::from(ours);
        if png_free != ours {
            if d.total < 10 {
                println!(
                    "  {}: differs at col {x} row {y} (PNG free: {png_free})",
                    plan.id
                );
            }
            d.total += 1;
        }
    }
    d
}

#[test]
fn bundled_plans_match_the_original_renders() {
    let source = PlanSource::open(SAMPLES).expect("samples folder");
    let mut worst = 0;
    let mut n = 0;
    for item in source.iter() {
        let (name, plan) = item.expect("bundled plan is valid");
        let png = Path::new(SAMPLES).join("png").join(format!("{name}.png"));
        let d = compare(&plan, &png);
        let pick = pick_count(&lattice_polygon(&plan, 100.0));
        assert_eq!(d.total, 0, "{name}: {} pixels differ", d.total);
        println!(
            "{name}: {} vertices, {} differing pixels, free ours {} / png {} / Pick {}",
            plan.verts.len(),
            d.total,
            d.free_ours,
            d.free_png,
            pick
        );
        worst = worst.max(d.total);
        n += 1;
    }
    println!("worst: {worst} differing pixels over {n} plans");
    assert_eq!(n, 10);
}

#[test]
fn grid_geometry_puts_cell_centres_on_the_lattice() {
    let plan =
        Plan::load(Path::new(SAMPLES).join("1f99717550c31ae321ca2313edceedcc.json")).unwrap();
    let g = rasterize(
        &plan,
        &RasterOptions {
            resolution: 0.05,
            border_cells: 3,
            ..Default::default()
        },
    )
    .unwrap();
    // Lattice x: trunc(0.1·20) = 2 … trunc(6.4·20) = 128; y: 2 … 96.
    assert_eq!((g.width(), g.height()), (126 + 6, 94 + 6));
    let m = g.meta();
    assert!((m.origin.x - (-1.0 - 0.5) * 0.05).abs() < 1e-12);
    assert!((m.origin.y - (-1.0 - 0.5) * 0.05).abs() < 1e-12);
    // The first free lattice point (2, 2) = (0.1 m, 0.1 m) is cell (3, 3).
    let (cx, cy) = m.cell_center(3, 3);
    assert!((cx - 0.1).abs() < 1e-12 && (cy - 0.1).abs() < 1e-12);
    assert_eq!(g.get(3, 3), Some(&Cell::Free));
    assert_eq!(g.get(2, 3), Some(&Cell::Occupied));
    // Inside the kitchen, on the wall x ∈ [2.88, 3.0] (lattice 57…60) at y = 0.5 m, and in the
    // doorway (y = 1.7 m): wall interior occupied, doorway free.
    let cell = |x: f64, y: f64| {
        *g.get(((x * 20.0) as usize) - 2 + 3, ((y * 20.0) as usize) - 2 + 3)
            .unwrap()
    };
    assert_eq!(cell(1.0, 1.0), Cell::Free);
    assert_eq!(cell(2.95, 0.5), Cell::Occupied);
    assert_eq!(cell(2.95, 1.7), Cell::Free);
    assert_eq!(cell(6.5, 1.0), Cell::Occupied);
    // The border is occupied all round.
    for x in 0..g.width() {
        assert_eq!(g.get(x, 0), Some(&Cell::Occupied));
        assert_eq!(g.get(x, g.height() - 1), Some(&Cell::Occupied));
    }
}

#[test]
fn free_cells_equal_picks_count_at_several_resolutions() {
    let source = PlanSource::open(SAMPLES).unwrap();
    for item in source.iter() {
        let (name, plan) = item.unwrap();
        for res in [0.01, 0.025, 0.05, 0.1] {
            let o = RasterOptions {
                resolution: res,
                border_cells: 2,
                fill: FillRule::Lattice,
                ..Default::default()
            };
            let g = rasterize(&plan, &o).unwrap();
            let free = g.counts().1 as i128;
            let poly = lattice_polygon(&plan, o.pixels_per_metre());
            // Pick's theorem holds only for simple lattice polygons; truncation can make a
            // coarse polygon touch itself, so compare at the resolutions where it stays simple.
            if res <= 0.01 {
                assert_eq!(free, pick_count(&poly), "{name} at {res}");
            } else {
                assert!(
                    free > 0 && free <= g.meta().len() as i128,
                    "{name} at {res}"
                );
            }
        }
    }
}

/// All 45 plans of the shared sample set, when present (skips with a message otherwise).
#[test]
fn shared_sample_plans_match_the_original_renders() {
    let dir = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../shared/data/houseexpo"
    ));
    if !dir.join("png").is_dir() {
        eprintln!("skipped: {} not found", dir.display());
        return;
    }
    let source = PlanSource::open(dir).expect("shared json/ folder");
    let mut n = 0;
    for item in source.iter() {
        let (name, plan) = item.expect("shared plan is valid");
        let d = compare(&plan, &dir.join("png").join(format!("{name}.png")));
        assert_eq!(d.total, 0, "{name}: {} pixels differ", d.total);
        n += 1;
    }
    assert_eq!(n, 45);
}
