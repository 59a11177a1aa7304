use super::*;

#[test]
fn lattice_fill_counts_inside_or_on() {
    // 4×3 rectangle from (1,1): lattice points inside or on = 5×4.
    let poly = [[1.0, 1.0], [5.0, 1.0], [5.0, 4.0], [1.0, 4.0]];
    let mut out = vec![false; 8 * 6];
    fill_polygon(&poly, 8, 6, true, &mut out, true);
    assert_eq!(out.iter().filter(|&&b| b).count(), 20);
    let mut out = vec![false; 8 * 6];
    fill_polygon(&poly, 8, 6, false, &mut out, true);
    // Half-open in y (top row excluded), closed in x.
    assert_eq!(out.iter().filter(|&&b| b).count(), 15);
}

#[test]
fn make_circle_is_a_symmetric_disc() {
    let c = make_circle(3);
    assert!(
        c.contains(&(3, 0)) && c.contains(&(-3, 0)) && c.contains(&(0, 3)) && c.contains(&(0, -3))
    );
    assert!(!c.contains(&(3, 3)));
    // Rounding grows the disc by at most half a pixel diagonal.
    assert!(
        c.iter()
            .all(|&(x, y)| ((x * x + y * y) as f64).sqrt() <= 3.0 + 0.5f64.sqrt())
    );
    assert!(c.contains(&(3, 2)));
}
