//! Benchmarks of the vectoriser (docs/benchmarks/vector.md):
//!
//! * `truth PLANS [N]`: vectorise the truth raster (0.05 m, HouseExpo's lattice rule) of the
//!   first N test-split plans of PLANS (a folder or json.tar.gz with a splits/ list) and score
//!   it against the plan's own polygon: the method's floor;
//! * `speed PLANS`: time vectorising a 1,000 × 1,000 map made of test plans' rasters side by
//!   side (release build: `cargo run --release -p floorplan --example vector_bench`);
//! * `plan JSON OUT`: one plan's truth raster vectorised into OUT/plan.{geojson,svg,dxf}.
use std::time::Instant;

use floorplan::score::{ScoreParams, score};
use floorplan::truth::Truth;
use floorplan::{VectorOptions, vectorize};
use geo::{Coord, LineString, MultiPolygon, Orient, Polygon, orient::Direction};
use houseexpo::{Plan, PlanSource, RasterOptions, Split, rasterize};
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};

fn test_plans(path: &str, n: usize) -> Vec<Plan> {
    let src = PlanSource::open(path)
        .and_then(|s| s.with_split(Split::Test))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    src.iter()
        .filter_map(Result::ok)
        .map(|(_, p)| p)
        .take(n)
        .collect()
}

fn plan_polygon(plan: &Plan) -> MultiPolygon<f64> {
    let mut cs: Vec<Coord<f64>> = plan
        .verts
        .iter()
        .map(|v| Coord { x: v[0], y: v[1] })
        .collect();
    cs.push(cs[0]);
    MultiPolygon::new(vec![
        Polygon::new(LineString::new(cs), vec![]).orient(Direction::Default),
    ])
}

fn truth_floor(path: &str, n: usize) {
    let opts = match std::env::var("OFFSET") {
        Ok(v) => VectorOptions {
            boundary_offset_cells: v.parse().unwrap_or(0.0),
            ..VectorOptions::default()
        },
        Err(_) => VectorOptions::default(),
    };
    let opts = VectorOptions {
        simplify_cells: std::env::var("SIMPLIFY")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(opts.simplify_cells),
        ..opts
    };
    println!(
        "boundary offset {} cells, simplify {} cells",
        opts.boundary_offset_cells, opts.simplify_cells
    );
    let params = ScoreParams::default();
    let plans = test_plans(path, n);
    let (mut iou, mut wf1, mut cf1, mut rooms_err, mut secs) =
        (Vec::new(), Vec::new(), Vec::new(), 0.0, 0.0);
    let (mut w_m, mut w_p, mut w_t, mut c_m, mut c_p, mut c_t) = (0, 0, 0, 0, 0, 0);
    for plan in &plans {
        let grid = rasterize(
            plan,
            &RasterOptions {
                border_cells: 4,
                ..RasterOptions::default()
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let m = grid.meta();
        let (x0, y0) = m.origin.transform(0.0, 0.0);
        let (x1, y1) = m.origin.transform(
            m.width as f64 * m.resolution,
            m.height as f64 * m.resolution,
        );
        let truth = Truth {
            free: plan_polygon(plan),
            window: [x0, y0, x1, y1],
            rooms: Some(plan.room_num as usize),
            resolution: Some(m.resolution),
        };
        let t0 = Instant::now();
        let Ok(v) = vectorize(&grid, &plan.id, &opts) else {
            println!("{}: no plan", plan.id);
            continue;
        };
        secs += t0.elapsed().as_secs_f64();
        let s = score(&v, &truth, &params);
        iou.push(s.iou);
        wf1.push(s.walls.f1());
        cf1.push(s.corners.f1());
        rooms_err += s.room_count_error().unwrap_or(0).unsigned_abs() as f64;
        (w_m, w_p, w_t) = (
            w_m + s.walls.matched,
            w_p + s.walls.predicted,
            w_t + s.walls.truth,
        );
        (c_m, c_p, c_t) = (
            c_m + s.corners.matched,
            c_p + s.corners.predicted,
            c_t + s.corners.truth,
        );
        if std::env::var_os("VERBOSE").is_some() {
            println!(
                "{} iou {:.4} wallF1 {:.3} cornerF1 {:.3} rooms {} vs {}",
                plan.id,
                s.iou,
                s.walls.f1(),
                s.corners.f1(),
                s.rooms_predicted,
                plan.room_num
            );
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let min = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min);
    let k = iou.len();
    println!("truth rasters at 0.05 m, {k} test plans of {path}:");
    println!(
        "  polygon IoU mean {:.4} (min {:.4})",
        mean(&iou),
        min(&iou)
    );
    println!(
        "  corner F1 mean {:.4}, pooled {:.4} ({c_m} of {c_p} predicted, {c_t} true)",
        mean(&cf1),
        2.0 * c_m as f64 / (c_p + c_t).max(1) as f64
    );
    println!(
        "  wall F1 mean {:.4}, pooled {:.4} ({w_m} of {w_p} predicted, {w_t} true)",
        mean(&wf1),
        2.0 * w_m as f64 / (w_p + w_t).max(1) as f64
    );
    println!(
        "  room count mean abs error {:.2}",
        rooms_err / k.max(1) as f64
    );
    println!(
        "  vectorise time mean {:.2} ms",
        1e3 * secs / k.max(1) as f64
    );
}

/// Test plans' rasters packed row by row into a `side × side` map at 0.05 m (unknown between).
fn big_map(path: &str, side: usize) -> TrinaryGrid {
    let meta = GridMeta::new(side, side, 0.05, Pose2::default());
    let mut big = TrinaryGrid::new(meta, Cell::Unknown);
    let (mut x, mut y, mut row_h) = (0usize, 0usize, 0usize);
    for plan in test_plans(path, 2000) {
        let Ok(g) = rasterize(
            &plan,
            &RasterOptions {
                border_cells: 4,
                ..RasterOptions::default()
            },
        ) else {
            continue;
        };
        if x + g.width() > side {
            (x, y, row_h) = (0, y + row_h, 0);
        }
        if y + g.height() > side {
            break;
        }
        for ((ix, iy), c) in g.iter_cells() {
            big.set(x + ix, y + iy, *c);
        }
        x += g.width();
        row_h = row_h.max(g.height());
    }
    big
}

/// Nanoseconds this thread has run on a CPU (Linux `schedstat`): on a shared machine the wall
/// clock also counts the time other processes held the core.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn speed(path: &str) {
    let big = big_map(path, 1000);
    let (u, f, o) = big.counts();
    let opts = VectorOptions::default();
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    let mut last = None;
    for _ in 0..7 {
        let (t0, c0) = (Instant::now(), cpu_ns());
        last = Some(vectorize(&big, "1000x1000", &opts).unwrap_or_else(|e| panic!("{e}")));
        times.push(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, cpu_ns()) {
            cpu.push((b - a) as f64 * 1e-9);
        }
    }
    times.sort_by(f64::total_cmp);
    cpu.sort_by(f64::total_cmp);
    if cpu.len() == 7 {
        println!(
            "CPU time of the vectorising thread: median {:.1} ms, min {:.1} ms",
            1e3 * cpu[3],
            1e3 * cpu[0]
        );
    }
    let p = last.unwrap_or_else(|| unreachable!());
    println!(
        "1000 × 1000 map ({f} free, {o} occupied, {u} unknown cells): median {:.1} ms, min {:.1} ms over 7 runs; {} walls, {} rooms, {} doors, {} free polygons",
        1e3 * times[3],
        1e3 * times[0],
        p.walls.len(),
        p.rooms.len(),
        p.doors.len(),
        p.free.len()
    );
}

/// Rasterise one plan at 0.05 m, vectorise it (HouseExpo rule) and write its plan files.
fn write_plan(json: &str, out: &str) {
    let plan = Plan::load(json).unwrap_or_else(|e| panic!("{e}"));
    let grid = rasterize(
        &plan,
        &RasterOptions {
            border_cells: 4,
            ..RasterOptions::default()
        },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let v = vectorize(&grid, json, &VectorOptions::houseexpo()).unwrap_or_else(|e| panic!("{e}"));
    let files = floorplan::export::write_all(&v, std::path::Path::new(out))
        .unwrap_or_else(|e| panic!("{e}"));
    println!(
        "{} walls, {} rooms, {} doors → {files:?}",
        v.walls.len(),
        v.rooms.len(),
        v.doors.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(2)
        .map(String::as_str)
        .unwrap_or("../shared/data/houseexpo-full/json.tar.gz");
    match args.get(1).map(String::as_str) {
        Some("truth") => truth_floor(
            path,
            args.get(3).and_then(|s| s.parse().ok()).unwrap_or(200),
        ),
        Some("speed") => speed(path),
        Some("plan") => write_plan(path, args.get(3).map(String::as_str).unwrap_or("plan")),
        _ => eprintln!("usage: vector_bench truth|speed [PLANS] [N] | plan JSON OUT"),
    }
}
