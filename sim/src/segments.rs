//! Wall segments with a uniform-grid index: exact ray casting and disc distance queries.
//!
//! Why segments and not the raster: a beam's range is then the exact distance to the plan's
//! wall (no cell quantisation, no diagonal leaks through 1-cell walls), glass can be a property
//! of a wall, and the cost per beam depends on the walls near the beam, not on its length in
//! cells. The uniform grid (buckets of a few cells) keeps each beam to a handful of
//! intersection tests; segments are registered in every bucket their line crosses.

/// A straight wall piece in world metres. `wall` is false for furniture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub wall: bool,
}

impl Segment {
    pub fn length(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }

    /// Distance from a point to the segment.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let (ex, ey) = (self.b[0] - self.a[0], self.b[1] - self.a[1]);
        let (wx, wy) = (p[0] - self.a[0], p[1] - self.a[1]);
        let l2 = ex * ex + ey * ey;
        let t = if l2 > 0.0 {
            ((wx * ex + wy * ey) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (wx - t * ex).hypot(wy - t * ey)
    }
}

/// Bucketed segment index over an axis-aligned box.
#[derive(Clone, Debug)]
pub struct SegmentIndex {
    segments: Vec<Segment>,
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// CSR: bucket b holds `items[starts[b]..starts[b+1]]`.
    starts: Vec<u32>,
    items: Vec<u32>,
}

/// The first surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    pub t: f64,
    pub segment: usize,
}

impl SegmentIndex {
    /// Index `segments` over the box `[origin, origin + (nx, ny)·cell]`.
    pub fn new(segments: Vec<Segment>, origin: [f64; 2], size: [f64; 2], cell: f64) -> Self {
        let nx = ((size[0] / cell).ceil() as usize).max(1);
        let ny = ((size[1] / cell).ceil() as usize).max(1);
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); nx * ny];
        for (k, s) in segments.iter().enumerate() {
            let (x0, y0) = ((s.a[0] - origin[0]) / cell, (s.a[1] - origin[1]) / cell);
            let (x1, y1) = ((s.b[0] - origin[0]) / cell, (s.b[1] - origin[1]) / cell);
            for (ix, iy) in ogm::ray_cells(x0, y0, x1, y1) {
                if ix >= 0 && iy >= 0 && (ix as usize) < nx && (iy as usize) < ny {
                    let b = iy as usize * nx + ix as usize;
                    if lists[b].last() != Some(&(k as u32)) {
                        lists[b].push(k as u32);
                    }
                }
            }
        }
        let mut starts = Vec::with_capacity(nx * ny + 1);
        let mut items = Vec::new();
        starts.push(0);
        for l in &lists {
            items.extend_from_slice(l);
            starts.push(items.len() as u32);
        }
        SegmentIndex {
            segments,
            origin,
            cell,
            nx,
            ny,
            starts,
            items,
        }
    }

    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    fn bucket(&self, ix: usize, iy: usize) -> &[u32] {
        let b = iy * self.nx + ix;
        &self.items[self.starts[b] as usize..self.starts[b + 1] as usize]
    }

    /// First segment hit by the ray `o + t·d` (`d` a unit vector) with `t_min < t <= t_max`,
    /// ignoring segments for which `skip` is true.
    pub fn cast(
        &self,
        o: [f64; 2],
        d: [f64; 2],
        t_min: f64,
        t_max: f64,
        skip: impl Fn(usize) -> bool,
    ) -> Option<RayHit> {
        let gx = (o[0] - self.origin[0]) / self.cell;
        let gy = (o[1] - self.origin[1]) / self.cell;
        let mut ix = gx.floor() as i64;
        let mut iy = gy.floor() as i64;
        let step_x: i64 = if d[0] > 0.0 { 1 } else { -1 };
        let step_y: i64 = if d[1] > 0.0 { 1 } else { -1 };
        let t_dx = if d[0] != 0.0 {
            self.cell / d[0].abs()
        } else {
            f64::INFINITY
        };
        let t_dy = if d[1] != 0.0 {
            self.cell / d[1].abs()
        } else {
            f64::INFINITY
        };
        let mut t_nx = if d[0] > 0.0 {
            ((ix + 1) as f64 - gx) * self.cell / d[0]
        } else if d[0] < 0.0 {
            (gx - ix as f64) * self.cell / -d[0]
        } else {
            f64::INFINITY
        };
        let mut t_ny = if d[1] > 0.0 {
            ((iy + 1) as f64 - gy) * self.cell / d[1]
        } else if d[1] < 0.0 {
            (gy - iy as f64) * self.cell / -d[1]
        } else {
            f64::INFINITY
        };
        let mut best: Option<RayHit> = None;
        let mut best_t = t_max;
        loop {
            if ix >= 0 && iy >= 0 && (ix as usize) < self.nx && (iy as usize) < self.ny {
                for &k in self.bucket(ix as usize, iy as usize) {
                    let k = k as usize;
                    if skip(k) {
                        continue;
                    }
                    if let Some(t) = ray_segment(o, d, &self.segments[k])
                        && t > t_min
                        && t <= best_t
                    {
                        // Equal t (a shared vertex): keep the lower index for determinism.
                        if t < best_t || best.is_none_or(|b| k < b.segment) {
                            best_t = t;
                            best = Some(RayHit { t, segment: k });
                        }
                    }
                }
            } else if (ix < 0 && step_x < 0)
                || (iy < 0 && step_y < 0)
                || (ix >= self.nx as i64 && step_x > 0)
                || (iy >= self.ny as i64 && step_y > 0)
            {
                return best; // left the indexed box for good
            }
            let t_exit = t_nx.min(t_ny);
            if best.is_some() && best_t <= t_exit {
                return best;
            }
            if t_exit > t_max {
                return best;
            }
            if t_nx < t_ny {
                ix += step_x;
                t_nx += t_dx;
            } else {
                iy += step_y;
                t_ny += t_dy;
            }
        }
    }

    /// Smallest distance from `p` to any segment within `radius` of it (`INFINITY` if none).
    pub fn min_distance(&self, p: [f64; 2], radius: f64) -> f64 {
        let x0 = (((p[0] - radius - self.origin[0]) / self.cell)
            .floor()
            .max(0.0)) as usize;
        let y0 = (((p[1] - radius - self.origin[1]) / self.cell)
            .floor()
            .max(0.0)) as usize;
        let x1f = ((p[0] + radius - self.origin[0]) / self.cell).floor();
        let y1f = ((p[1] + radius - self.origin[1]) / self.cell).floor();
        if x1f < 0.0 || y1f < 0.0 {
            return f64::INFINITY;
        }
        let x1 = (x1f as usize).min(self.nx - 1);
        let y1 = (y1f as usize).min(self.ny - 1);
        let mut best = f64::INFINITY;
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                for &k in self.bucket(ix, iy) {
                    best = best.min(self.segments[k as usize].distance(p));
                }
            }
        }
        best
    }
}

/// Ray parameter `t >= 0` where `o + t·d` crosses segment `s`, if it does.
#[inline]
fn ray_segment(o: [f64; 2], d: [f64; 2], s: &Segment) -> Option<f64> {
    let (ex, ey) = (s.b[0] - s.a[0], s.b[1] - s.a[1]);
    let denom = d[0] * ey - d[1] * ex;
    if denom == 0.0 {
        return None; // parallel: a grazing ray never "hits" a wall's face
    }
    let (wx, wy) = (s.a[0] - o[0], s.a[1] - o[1]);
    let t = (wx * ey - wy * ex) / denom;
    let u = (wx * d[1] - wy * d[0]) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> SegmentIndex {
        let p = [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]];
        let segs = (0..4)
            .map(|i| Segment {
                a: p[i],
                b: p[(i + 1) % 4],
                wall: true,
            })
            .collect();
        SegmentIndex::new(segs, [-1.0, -1.0], [6.0, 5.0], 0.3)
    }

    #[test]
    fn cast_returns_exact_distances_and_respects_skip() {
        let idx = square();
        let h = idx
            .cast([1.0, 1.0], [1.0, 0.0], 0.0, 10.0, |_| false)
            .unwrap();
        assert!((h.t - 3.0).abs() < 1e-12);
        assert_eq!(h.segment, 1);
        let d = std::f64::consts::FRAC_1_SQRT_2;
        let h = idx
            .cast([1.0, 1.0], [-d, -d], 0.0, 10.0, |_| false)
            .unwrap();
        assert!((h.t - 2f64.sqrt()).abs() < 1e-12);
        // Out of range.
        assert!(
            idx.cast([1.0, 1.0], [1.0, 0.0], 0.0, 2.5, |_| false)
                .is_none()
        );
        // Through the skipped wall to nothing beyond.
        assert!(
            idx.cast([1.0, 1.0], [1.0, 0.0], 0.0, 10.0, |k| k == 1)
                .is_none()
        );
        assert!((idx.min_distance([1.0, 1.0], 1.5) - 1.0).abs() < 1e-12);
        assert!(idx.min_distance([2.0, 1.5], 0.5).is_infinite());
    }
}
