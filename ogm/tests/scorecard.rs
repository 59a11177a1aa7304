//! The floor-plan scorecard on hand-made maps whose scores are known by counting.
use ogm::metrics::scorecard::{convex_hull_mask, scorecard};
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};

fn grid(w: usize, h: usize, f: impl Fn(usize, usize) -> Cell) -> TrinaryGrid {
    let mut g = Grid::new(GridMeta::new(w, h, 0.05, Pose2::default()), Cell::Unknown);
    for y in 0..h {
        for x in 0..w {
            g.set(x, y, f(x, y));
        }
    }
    g
}

/// Free left of a wall column at `wall_x`, unknown right of it.
fn half_room(wall_x: usize) -> TrinaryGrid {
    grid(40, 30, |x, _| match x.cmp(&wall_x) {
        std::cmp::Ordering::Less => Cell::Free,
        std::cmp::Ordering::Equal => Cell::Occupied,
        std::cmp::Ordering::Greater => Cell::Unknown,
    })
}

#[test]
fn a_wall_shifted_by_one_two_and_three_cells() {
    let truth = half_room(20);
    let perfect = scorecard(&truth, &truth, &truth).unwrap();
    assert_eq!(perfect.wall_f1_1.f1, 1.0);
    assert_eq!(perfect.false_walls, 0.0);
    assert_eq!(perfect.leak, 0.0);
    assert_eq!(perfect.free_recall_hull, 1.0);

    let s1 = scorecard(&half_room(21), &truth, &truth).unwrap();
    assert_eq!(
        (s1.wall_f1_1.f1, s1.wall_f1_2.f1, s1.false_walls),
        (1.0, 1.0, 0.0)
    );
    let s2 = scorecard(&half_room(22), &truth, &truth).unwrap();
    assert_eq!(
        (s2.wall_f1_1.f1, s2.wall_f1_2.f1, s2.false_walls),
        (0.0, 1.0, 0.0)
    );
    assert_eq!(
        s2.leak, 0.0,
        "free cells within 2 of the true free space are no leak"
    );
    let s3 = scorecard(&half_room(23), &truth, &truth).unwrap();
    assert_eq!(
        (s3.wall_f1_1.f1, s3.wall_f1_2.f1, s3.false_walls),
        (0.0, 0.0, 1.0)
    );
    // Free columns 0..=22, of which x = 22 is 3 cells from the true free space (x ≤ 19).
    assert!((s3.leak - 1.0 / 23.0).abs() < 1e-12, "{}", s3.leak);
}

#[test]
fn a_leak_fan_beyond_the_wall() {
    let truth = half_room(20);
    let fan = grid(40, 30, |x, y| {
        if x < 20 || (21..=30).contains(&x) && (10..15).contains(&y) {
            Cell::Free
        } else if x == 20 {
            Cell::Occupied
        } else {
            Cell::Unknown
        }
    });
    let s = scorecard(&fan, &fan, &truth).unwrap();
    // 9 columns (x = 22..=30) × 5 rows leak, of 20 × 30 + 10 × 5 free cells.
    assert!((s.leak - 45.0 / 650.0).abs() < 1e-12, "{}", s.leak);
    assert_eq!(s.false_walls, 0.0);
    assert_eq!(s.wall_f1_1.f1, 1.0);
}

#[test]
fn an_unobserved_room_does_not_count_against_recall() {
    // Two rooms, walls round the border and at x = 20; the robot saw only the left room.
    let (w, h) = (60, 30);
    let wall = |x: usize, y: usize| x == 0 || x == 20 || x == w - 1 || y == 0 || y == h - 1;
    let truth = grid(w, h, |x, y| {
        if wall(x, y) {
            Cell::Occupied
        } else {
            Cell::Free
        }
    });
    let input = grid(w, h, |x, y| {
        if x > 20 {
            Cell::Unknown
        } else if wall(x, y) {
            Cell::Occupied
        } else {
            Cell::Free
        }
    });
    let s = scorecard(&input, &input, &truth).unwrap();
    // True walls within 3 cells of a known cell: x = 0 and x = 20 (30 each) and the top and
    // bottom rows for x in 1..=23 except 20 (22 each): 104. Of the top/bottom cells at
    // x = 21, 22, 23 (distance 1, 2, 3 to the seen wall) @1 matches one, @2 two.
    assert!(
        (s.wall_f1_1.recall - 100.0 / 104.0).abs() < 1e-12,
        "{:?}",
        s.wall_f1_1
    );
    assert!(
        (s.wall_f1_2.recall - 102.0 / 104.0).abs() < 1e-12,
        "{:?}",
        s.wall_f1_2
    );
    assert_eq!(s.wall_f1_1.precision, 1.0);
    assert_eq!(
        s.free_recall_hull, 1.0,
        "every true free cell in the seen room is free"
    );

    // Half the seen room left unknown: the hull still spans the room, so recall halves.
    let patchy = grid(w, h, |x, y| {
        if x > 20 || (y >= 15 && !wall(x, y)) {
            Cell::Unknown
        } else {
            input.get(x, y).copied().unwrap_or(Cell::Unknown)
        }
    });
    let s = scorecard(&patchy, &input, &truth).unwrap();
    // Free cells x 1..=19: rows 1..=14 observed of rows 1..=28.
    assert!(
        (s.free_recall_hull - 14.0 / 28.0).abs() < 1e-12,
        "{}",
        s.free_recall_hull
    );
}

#[test]
fn furniture_counts_as_false_walls() {
    let truth = half_room(20);
    let furnished = grid(40, 30, |x, y| {
        if (5..8).contains(&x) && (5..8).contains(&y) {
            Cell::Occupied
        } else {
            truth.get(x, y).copied().unwrap_or(Cell::Unknown)
        }
    });
    let s = scorecard(&furnished, &truth, &truth).unwrap();
    // A 3 × 3 box far from the wall: 9 false of 30 + 9 occupied cells.
    assert!(
        (s.false_walls - 9.0 / 39.0).abs() < 1e-12,
        "{}",
        s.false_walls
    );
    assert!((s.wall_f1_2.precision - 30.0 / 39.0).abs() < 1e-12);
    assert_eq!(s.wall_f1_2.recall, 1.0);
}

#[test]
fn the_hull_of_an_l_fills_its_missing_corner_by_the_diagonal() {
    let l = grid(20, 20, |x, y| {
        if x < 10 || y < 10 {
            Cell::Free
        } else {
            Cell::Unknown
        }
    });
    let hull = convex_hull_mask(&l);
    // The L's 300 cells plus those of the missing square with x + y ≤ 28: 45.
    assert_eq!(hull.data().iter().filter(|&&b| b).count(), 345);
    let truth = grid(20, 20, |_, _| Cell::Free);
    let s = scorecard(&l, &l, &truth).unwrap();
    assert!((s.free_recall_hull - 300.0 / 345.0).abs() < 1e-12);
}

#[test]
fn grids_of_different_sizes_are_refused() {
    let a = half_room(20);
    let b = grid(10, 10, |_, _| Cell::Free);
    let e = scorecard(&a, &a, &b).unwrap_err().to_string();
    assert!(e.contains("40×30") && e.contains("10×10"), "{e}");
}
