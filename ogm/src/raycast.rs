/// Cells crossed by the segment between two points given in continuous cell coordinates
/// (cell (i, j) spans [i, i+1) × [j, j+1)), in order from the start cell to the end cell, both
/// included. Exact grid traversal (Amanatides & Woo): every cell the segment touches appears,
/// so thin walls cannot be skipped diagonally as with rounded radius sampling.
pub fn ray_cells(x0: f64, y0: f64, x1: f64, y1: f64) -> RayCells {
    let (ix, iy) = (x0.floor() as i64, y0.floor() as i64);
    let (ex, ey) = (x1.floor() as i64, y1.floor() as i64);
    let (dx, dy) = (x1 - x0, y1 - y0);
    let step_x = if dx > 0.0 { 1 } else { -1 };
    let step_y = if dy > 0.0 { 1 } else { -1 };
    let t_delta_x = if dx != 0.0 {
        (1.0 / dx).abs()
    } else {
        f64::INFINITY
    };
    let t_delta_y = if dy != 0.0 {
        (1.0 / dy).abs()
    } else {
        f64::INFINITY
    };
    let t_max_x = if dx > 0.0 {
        (ix as f64 + 1.0 - x0) / dx
    } else if dx < 0.0 {
        (x0 - ix as f64) / -dx
    } else {
        f64::INFINITY
    };
    let t_max_y = if dy > 0.0 {
        (iy as f64 + 1.0 - y0) / dy
    } else if dy < 0.0 {
        (y0 - iy as f64) / -dy
    } else {
        f64::INFINITY
    };
    RayCells {
        ix,
        iy,
        ex,
        ey,
        step_x,
        step_y,
        t_max_x,
        t_max_y,
        t_delta_x,
        t_delta_y,
        remaining: ((ex - ix).abs() + (ey - iy).abs()) as u64 + 1,
    }
}

/// Iterator returned by [`ray_cells`].
#[derive(Clone, Debug)]
pub struct RayCells {
    ix: i64,
    iy: i64,
    ex: i64,
    ey: i64,
    step_x: i64,
    step_y: i64,
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    // Manhattan cell distance bounds the walk, so rounding at corners can never loop forever.
    remaining: u64,
}

impl Iterator for RayCells {
    type Item = (i64, i64);

    fn next(&mut self) -> Option<(i64, i64)> {
        if self.remaining == 0 {
            return None;
        }
        let out = (self.ix, self.iy);
        self.remaining -= 1;
        if out == (self.ex, self.ey) {
            self.remaining = 0;
            return Some(out);
        }
        if self.t_max_x < self.t_max_y {
            self.ix += self.step_x;
            self.t_max_x += self.t_delta_x;
        } else {
            self.iy += self.step_y;
            self.t_max_y += self.t_delta_y;
        }
        Some(out)
    }
}

/// Bresenham's line between integer cells `a` and `b`, both included, each cell visited once in
/// order (for drawing; for ray updates use [`ray_cells`], which misses no touched cell).
pub fn line_cells(a: (i64, i64), b: (i64, i64), mut visit: impl FnMut(i64, i64)) {
    let (mut x, mut y) = a;
    let (dx, dy) = ((b.0 - x).abs(), -(b.1 - y).abs());
    let (sx, sy) = (if x < b.0 { 1 } else { -1 }, if y < b.1 { 1 } else { -1 });
    let mut err = dx + dy;
    loop {
        visit(x, y);
        if (x, y) == b {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizontal_and_diagonal_rays() {
        let c: Vec<_> = ray_cells(0.5, 0.5, 3.5, 0.5).collect();
        assert_eq!(c, vec![(0, 0), (1, 0), (2, 0), (3, 0)]);
        let c: Vec<_> = ray_cells(0.2, 0.5, 2.7, 2.1).collect();
        assert_eq!(c.first(), Some(&(0, 0)));
        assert_eq!(c.last(), Some(&(2, 2)));
        // 4-connected: each step changes one coordinate by one.
        for w in c.windows(2) {
            assert_eq!((w[1].0 - w[0].0).abs() + (w[1].1 - w[0].1).abs(), 1);
        }
        let c: Vec<_> = ray_cells(3.5, 3.5, 0.5, 1.5).collect();
        assert_eq!(c.first(), Some(&(3, 3)));
        assert_eq!(c.last(), Some(&(0, 1)));
        assert_eq!(ray_cells(1.2, 1.3, 1.7, 1.9).count(), 1);
    }
}
