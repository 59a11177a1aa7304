//! Map metrics on hand-made grids with known answers.
use ogm::metrics::{MetricsError, MetricsOptions, boundary_f1, compare, known_mask};
use ogm::{Cell, Grid, GridMeta, Pose2, TrinaryGrid};

use Cell::{Free as F, Occupied as O, Unknown as U};

fn grid(w: usize, h: usize, cells: Vec<Cell>) -> TrinaryGrid {
    Grid::from_vec(GridMeta::new(w, h, 0.05, Pose2::default()), cells).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn class_scores_on_four_cells() {
    let truth = grid(4, 1, vec![O, O, F, F]);
    let pred = grid(4, 1, vec![O, F, F, U]);
    let m = compare(&pred, &truth, None, &MetricsOptions::default()).unwrap();
    assert_eq!(m.scored_cells, 4);
    assert!(close(m.accuracy, 0.5));
    let o = m.occupied;
    assert_eq!((o.true_pos, o.false_pos, o.false_neg), (1, 0, 1));
    assert!(
        close(o.iou, 0.5)
            && close(o.precision, 1.0)
            && close(o.recall, 0.5)
            && close(o.f1, 2.0 / 3.0)
    );
    let f = m.free;
    assert_eq!((f.true_pos, f.false_pos, f.false_neg), (1, 1, 1));
    assert!(
        close(f.iou, 1.0 / 3.0)
            && close(f.precision, 0.5)
            && close(f.recall, 0.5)
            && close(f.f1, 0.5)
    );
}

#[test]
fn mask_excludes_cells() {
    let truth = grid(4, 1, vec![O, O, F, F]);
    let pred = grid(4, 1, vec![O, F, F, U]);
    let mask = Grid::from_vec(*truth.meta(), vec![true, true, true, false]).unwrap();
    let m = compare(&pred, &truth, Some(&mask), &MetricsOptions::default()).unwrap();
    assert_eq!(m.scored_cells, 3);
    assert!(close(m.accuracy, 2.0 / 3.0));
    assert_eq!(
        (m.free.true_pos, m.free.false_pos, m.free.false_neg),
        (1, 1, 0)
    );
    assert!(close(m.free.iou, 0.5) && close(m.free.recall, 1.0) && close(m.free.f1, 2.0 / 3.0));
    // known_mask drops cells the truth does not know.
    let truth_u = grid(3, 1, vec![U, F, O]);
    let pred_u = grid(3, 1, vec![F, F, O]);
    let all = compare(&pred_u, &truth_u, None, &MetricsOptions::default()).unwrap();
    assert_eq!(all.free.false_pos, 1);
    let known = compare(
        &pred_u,
        &truth_u,
        Some(&known_mask(&truth_u)),
        &MetricsOptions::default(),
    )
    .unwrap();
    assert_eq!((known.scored_cells, known.free.false_pos), (2, 0));
    assert!(close(known.accuracy, 1.0));
}

#[test]
fn empty_classes_score_one_when_absent_from_both_and_zero_otherwise() {
    let truth = grid(3, 1, vec![F, F, F]);
    let m = compare(&truth, &truth, None, &MetricsOptions::default()).unwrap();
    assert!(
        close(m.occupied.iou, 1.0) && close(m.occupied.precision, 1.0) && close(m.occupied.f1, 1.0)
    );
    assert!(close(m.boundary.f1, 1.0));
    let pred = grid(3, 1, vec![F, O, F]);
    let m = compare(&pred, &truth, None, &MetricsOptions::default()).unwrap();
    assert!(
        close(m.occupied.iou, 0.0)
            && close(m.occupied.precision, 0.0)
            && close(m.occupied.recall, 0.0)
    );
    assert_eq!(m.boundary.pred_cells, 1);
    assert!(close(m.boundary.f1, 0.0));
}

/// A 10×10 free square with a vertical wall in column `x` over rows `y0..y1`.
fn wall(x: usize, y0: usize, y1: usize) -> TrinaryGrid {
    let mut g = grid(10, 10, vec![F; 100]);
    for y in y0..y1 {
        g.set(x, y, O);
    }
    g
}

#[test]
fn boundary_f1_with_tolerance() {
    let truth = wall(5, 0, 10);
    let shifted = wall(6, 0, 10);
    let b0 = boundary_f1(&shifted, &truth, None, 0.0).unwrap();
    assert_eq!(
        (
            b0.pred_cells,
            b0.true_cells,
            b0.matched_pred,
            b0.matched_true
        ),
        (10, 10, 0, 0)
    );
    assert!(close(b0.f1, 0.0));
    assert!(close(
        boundary_f1(&shifted, &truth, None, 1.0).unwrap().f1,
        1.0
    ));
    let two = wall(7, 0, 10);
    assert!(close(boundary_f1(&two, &truth, None, 1.9).unwrap().f1, 0.0));
    assert!(close(boundary_f1(&two, &truth, None, 2.0).unwrap().f1, 1.0));
    // Half a wall in the right place: precision 1, recall 0.5 (tolerance 0 counts only exact cells).
    let half = wall(5, 0, 5);
    let b = boundary_f1(&half, &truth, None, 0.0).unwrap();
    assert!(close(b.precision, 1.0) && close(b.recall, 0.5) && close(b.f1, 2.0 / 3.0));
    // With tolerance 1 the true cell just above the half wall (row 5) is matched too: recall 0.6.
    let b = boundary_f1(&half, &truth, None, 1.0).unwrap();
    assert!(close(b.recall, 0.6), "{b:?}");
    // Euclidean: a one-cell diagonal shift needs tolerance √2.
    let diag_t = grid(3, 3, vec![O, F, F, F, F, F, F, F, F]);
    let diag_p = grid(3, 3, vec![F, F, F, F, O, F, F, F, F]);
    assert!(close(
        boundary_f1(&diag_p, &diag_t, None, 1.0).unwrap().f1,
        0.0
    ));
    assert!(close(
        boundary_f1(&diag_p, &diag_t, None, 2f64.sqrt()).unwrap().f1,
        1.0
    ));
}

#[test]
fn boundary_mask_restricts_both_sides() {
    let truth = wall(5, 0, 10);
    let half = wall(5, 0, 5);
    let mask = Grid::from_vec(*truth.meta(), (0..100).map(|i| i / 10 < 5).collect()).unwrap();
    let b = boundary_f1(&half, &truth, Some(&mask), 0.0).unwrap();
    assert_eq!((b.pred_cells, b.true_cells), (5, 5));
    assert!(close(b.f1, 1.0));
}

#[test]
fn interior_wall_cells_are_not_boundary() {
    // A 3-cell-thick wall: only its two faces are boundary.
    let mut g = grid(7, 3, vec![F; 21]);
    for y in 0..3 {
        for x in 2..5 {
            g.set(x, y, O);
        }
    }
    let b = ogm::metrics::boundary_cells(&g);
    let cols: Vec<usize> = (0..7).filter(|&x| *b.get(x, 1).unwrap()).collect();
    assert_eq!(cols, vec![2, 4]);
}

#[test]
fn size_mismatch_and_bad_tolerance_are_errors() {
    let a = grid(2, 1, vec![F, F]);
    let b = grid(1, 2, vec![F, F]);
    let e = compare(&a, &b, None, &MetricsOptions::default()).unwrap_err();
    assert_eq!(
        e,
        MetricsError::SizeMismatch {
            what: "the prediction",
            w: 2,
            h: 1,
            tw: 1,
            th: 2
        }
    );
    assert!(e.to_string().contains("2×1") && e.to_string().contains("1×2"));
    let opts = MetricsOptions {
        boundary_tolerance_cells: f64::NAN,
    };
    assert!(matches!(
        compare(&a, &a, None, &opts),
        Err(MetricsError::BadTolerance(_))
    ));
}

#[test]
fn metrics_serialize_to_json_shape() {
    let t = wall(5, 0, 10);
    let m = compare(&t, &t, None, &MetricsOptions::default()).unwrap();
    let v = serde_json::to_value(m).unwrap();
    assert_eq!(v["occupied"]["iou"], 1.0);
    assert_eq!(v["boundary"]["tolerance_cells"], 1.0);
    assert_eq!(v["scored_cells"], 100);
}
