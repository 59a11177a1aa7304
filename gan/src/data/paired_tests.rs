use super::*;

#[test]
fn paired_target_keeps_the_truth_near_observed_cells_only() {
    // 8×8: the robot saw one free cell at (1, 1); the truth is a wall column at x = 5
    // and free elsewhere.
    let s = 8;
    let mut a = vec![0.0f32; s * s];
    a[s + 1] = 1.0;
    let truth: Vec<f32> = (0..s * s)
        .map(|i| if i % s == 5 { -1.0 } else { 1.0 })
        .collect();
    let PairedTarget {
        target: t,
        weight: w,
        ..
    } = paired_target(&a, &truth, s, 2, 3.0, 0);
    for y in 0..s {
        for x in 0..s {
            let near = x <= 3 && y <= 3;
            let want = if near { truth[y * s + x] } else { 0.0 };
            assert_eq!(t[y * s + x], want, "cell ({x}, {y})");
            assert_eq!(w[y * s + x], 1.0, "no target wall within reach");
        }
    }
    // Radius 4 reaches the wall column: those target cells are walls, weighted.
    let PairedTarget {
        target: t,
        weight: w,
        ..
    } = paired_target(&a, &truth, s, 4, 3.0, 0);
    assert_eq!((t[5], w[5]), (-1.0, 3.0));
    assert_eq!((t[6], w[6]), (0.0, 1.0), "x = 6 is 5 cells away");
    assert_eq!(known_fraction(&a), 1.0 / 64.0);

    // With a 1-cell tolerance the target walls are in `walls` (the recall term), the cells
    // next to them cost ¼ in the L1, and everything else 1.
    let p = paired_target(&a, &truth, s, 4, 3.0, 1);
    assert_eq!((p.target[5], p.walls[5], p.weight[5]), (-1.0, 1.0, 1.0));
    assert_eq!((p.walls[4], p.weight[4]), (0.0, 0.25));
    assert_eq!((p.walls[3], p.weight[3]), (0.0, 1.0));
    assert_eq!(
        p.walls.iter().sum::<f32>(),
        6.0,
        "rows 0..=5 of the wall are in reach"
    );
}

#[test]
fn registered_target_corrects_only_what_the_truth_makes_unambiguous() {
    // 20×20. Truth: free for x ≤ 12, a wall column at x = 13, outside the plan beyond.
    let s = 20;
    let at = |x: usize, y: usize| y * s + x;
    let truth: Vec<f32> = (0..s * s)
        .map(|i| match i % s {
            0..=12 => 1.0,
            13 => -1.0,
            _ => 0.0,
        })
        .collect();
    // The robot's map: free x ∈ 2..=10 (rows 2..=17), its wall drifted to x = 11 for rows
    // 2..=8; rows 9..=17 look through a glass wall (free up to x = 17); furniture at
    // (5, 5); a spurious return outside the building at (17, 3).
    let mut a = vec![0.0f32; s * s];
    for y in 2..=17 {
        for x in 2..=10 {
            a[at(x, y)] = 1.0;
        }
        if y <= 8 {
            a[at(11, y)] = -1.0;
        } else {
            for x in 11..=17 {
                a[at(x, y)] = 1.0;
            }
        }
    }
    a[at(5, 5)] = -1.0;
    a[at(17, 3)] = -1.0;
    let params = Registered {
        radius: 1,
        margin: 2,
        wall_weight: 3.0,
        tolerance: 0,
        change_weight: 1.0,
        drift_reach: 0,
    };
    let p = registered_target(&a, &truth, s, &params);
    let t = |x, y| Cell::from_tensor(p.target[at(x, y)]);
    use Cell::{Free, Occupied, Unknown};
    assert_eq!(
        t(11, 5),
        Occupied,
        "a wall 2 cells off the true one is kept"
    );
    assert_eq!(t(13, 5), Unknown, "and not moved onto the true position");
    assert_eq!(t(5, 5), Free, "furniture inside the plan is removed");
    assert_eq!(t(17, 3), Unknown, "a return outside the plan is removed");
    assert_eq!(t(13, 14), Occupied, "the wall seen through is asked for");
    assert_eq!(t(13, 9), Free, "but not within 2 cells of an observed wall");
    assert_eq!(
        (t(15, 12), t(16, 12)),
        (Free, Unknown),
        "rays leaving the plan are cut"
    );
    assert_eq!(
        (t(1, 5), t(0, 5)),
        (Free, Unknown),
        "free holes within reach are filled"
    );
    assert_eq!(
        (t(13, 18), t(13, 19)),
        (Occupied, Unknown),
        "walls within reach"
    );
    assert_eq!(t(4, 10), Free);
    assert_eq!(p.weight[at(11, 5)], 3.0);
    assert_eq!(
        p.weight[at(5, 5)],
        3.0,
        "a removed wall weighs as a kept one"
    );
    assert_eq!(p.weight[at(4, 10)], 1.0);
    // Corrections can weigh more: a cut ray and added walls, not a removed or kept wall
    // or a filled hole.
    let q = registered_target(
        &a,
        &truth,
        s,
        &Registered {
            change_weight: 5.0,
            ..params
        },
    );
    assert_eq!(q.weight[at(5, 5)], 3.0);
    assert_eq!(q.weight[at(16, 12)], 5.0);
    assert_eq!(q.weight[at(13, 14)], 15.0);
    assert_eq!(q.weight[at(13, 18)], 15.0);
    assert_eq!(q.weight[at(11, 5)], 3.0);
    assert_eq!(q.weight[at(1, 5)], 1.0);
    assert_eq!(q.target, p.target);
    let walls = p.walls.iter().sum::<f32>();
    // 7 kept drifted cells and rows 11..=18 of the true wall (rows 9 and 10 are within 2
    // cells of the observed wall's end at (11, 8)).
    assert_eq!(walls, 7.0 + 8.0);
}

#[test]
fn registered_target_keeps_a_lone_drifted_wall_and_removes_a_ghost() {
    // 24×24. Truth: free for x ≤ 15, a wall column at x = 16, outside the plan beyond.
    let s = 24;
    let at = |x: usize, y: usize| y * s + x;
    let truth: Vec<f32> = (0..s * s)
        .map(|i| match i % s {
            0..=15 => 1.0,
            16 => -1.0,
            _ => 0.0,
        })
        .collect();
    // Rows 2..=8 saw the wall twice: on its place, and 4 cells off (a ghost). Rows
    // 12..=20 saw it only 4 cells off, as drift put it. Furniture at (3, 5).
    let mut a = vec![0.0f32; s * s];
    for y in 2..=20 {
        for x in 2..=11 {
            a[at(x, y)] = 1.0;
        }
        a[at(12, y)] = -1.0;
        if y <= 8 {
            for x in 13..=15 {
                a[at(x, y)] = 1.0;
            }
            a[at(16, y)] = -1.0;
        }
    }
    a[at(3, 5)] = -1.0;
    let strict = Registered {
        radius: 4,
        margin: 2,
        wall_weight: 3.0,
        tolerance: 0,
        change_weight: 1.0,
        drift_reach: 0,
    };
    let drift = Registered {
        drift_reach: 6,
        ..strict
    };
    use Cell::{Free, Occupied, Unknown};
    let p = registered_target(&a, &truth, s, &strict);
    let q = registered_target(&a, &truth, s, &drift);
    let t = |p: &PairedTarget, x, y| Cell::from_tensor(p.target[at(x, y)]);
    for y in [3, 5, 8] {
        assert_eq!(
            (t(&p, 12, y), t(&q, 12, y)),
            (Free, Free),
            "a ghost goes, row {y}"
        );
        assert_eq!((t(&p, 16, y), t(&q, 16, y)), (Occupied, Occupied));
    }
    for y in [16, 18, 20] {
        assert_eq!(
            t(&p, 12, y),
            Free,
            "without a drift reach the lone wall goes"
        );
        assert_eq!(t(&p, 16, y), Occupied, "and the true one is asked for");
        assert_eq!(
            t(&q, 12, y),
            Occupied,
            "with it the lone wall stays, row {y}"
        );
        assert_eq!(
            (t(&q, 14, y), t(&q, 16, y)),
            (Unknown, Unknown),
            "nothing behind it"
        );
    }
    // Within the reach of the registered copy's end the lone wall counts as its ghost.
    assert_eq!(t(&q, 12, 12), Free);
    assert_eq!(t(&q, 3, 5), Free, "furniture beyond the reach still goes");
    assert_eq!(q.weight[at(12, 18)], 3.0);
}

#[test]
fn dilate_mask_is_the_chebyshev_ball() {
    let (w, h) = (7, 5);
    let mut m = vec![false; w * h];
    m[2 * w + 1] = true; // (1, 2)
    m[6] = true; // (6, 0)
    let d = dilate_mask(&m, w, h, 2);
    for y in 0..h {
        for x in 0..w {
            let near = |(px, py): (i64, i64)| (x as i64 - px).abs().max((y as i64 - py).abs()) <= 2;
            assert_eq!(d[y * w + x], near((1, 2)) || near((6, 0)), "({x}, {y})");
        }
    }
    assert_eq!(dilate_mask(&m, w, h, 0), m);
}
