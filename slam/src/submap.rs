//! Submaps: a log-odds grid (`ogm::LogOddsGrid`, Cartographer's hit/miss/clamps) built from a
//! run of consecutive scans in the local frame, plus a fast probability view for matching.
use ogm::{GridMeta, LogOddsGrid, LogOddsParams, Pose2};

/// A scan reduced to what the mapper needs, in the sensor frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScanPoints {
    /// Real returns (metres).
    pub hits: Vec<(f64, f64)>,
    /// Ends of "no return" beams, clipped at the free-ray length: clear space, never a hit.
    pub misses: Vec<(f64, f64)>,
}

impl ScanPoints {
    /// Points of a [`crate::LaserScan`]: returns in `(min_range, max_range)`, and each no-return
    /// (or beyond `max_range`) beam as a free ray of `max_free_ray` metres (0 disables).
    pub fn from_scan(
        scan: &crate::LaserScan,
        min_range: f64,
        max_range: f64,
        max_free_ray: f64,
    ) -> ScanPoints {
        let mut p = ScanPoints::default();
        for (i, &r) in scan.ranges.iter().enumerate() {
            let a = scan.angle(i);
            if scan.is_return(r, min_range, max_range) {
                p.hits.push((r as f64 * a.cos(), r as f64 * a.sin()));
            } else if max_free_ray > 0.0 && r.is_finite() && r as f64 > min_range {
                let len = max_free_ray.min(r as f64);
                p.misses.push((len * a.cos(), len * a.sin()));
            }
        }
        p
    }

    /// Bounding box (min, max) of all points under `world_from_sensor`, origin included.
    pub fn bounds(&self, pose: &Pose2) -> ((f64, f64), (f64, f64)) {
        let mut lo = (pose.x, pose.y);
        let mut hi = lo;
        for &(x, y) in self.hits.iter().chain(&self.misses) {
            let (wx, wy) = pose.transform(x, y);
            lo = (lo.0.min(wx), lo.1.min(wy));
            hi = (hi.0.max(wx), hi.1.max(wy));
        }
        (lo, hi)
    }
}

/// Keep one point per `size` voxel (the first, in beam order); `size <= 0` keeps all.
pub fn voxel_filter(points: &[(f64, f64)], size: f64) -> Vec<(f64, f64)> {
    if size <= 0.0 {
        return points.to_vec();
    }
    let mut seen = std::collections::HashSet::new();
    points
        .iter()
        .copied()
        .filter(|&(x, y)| seen.insert(((x / size).floor() as i64, (y / size).floor() as i64)))
        .collect()
}

/// Insert one scan into a log-odds grid at `world_from_sensor`.
pub fn insert_points(grid: &mut LogOddsGrid, pose: &Pose2, points: &ScanPoints) {
    let n = points.hits.len() + points.misses.len();
    let mut ends = Vec::with_capacity(n);
    let mut hit = Vec::with_capacity(n);
    for &(x, y) in &points.hits {
        ends.push(pose.transform(x, y));
        hit.push(true);
    }
    for &(x, y) in &points.misses {
        ends.push(pose.transform(x, y));
        hit.push(false);
    }
    grid.insert_scan((pose.x, pose.y), &ends, &hit);
}

/// Geometry covering `lo..hi` plus `margin` metres, snapped to the resolution.
pub fn meta_covering(lo: (f64, f64), hi: (f64, f64), margin: f64, resolution: f64) -> GridMeta {
    let x0 = ((lo.0 - margin) / resolution).floor() * resolution;
    let y0 = ((lo.1 - margin) / resolution).floor() * resolution;
    let w = ((hi.0 + margin - x0) / resolution).ceil().max(1.0) as usize;
    let h = ((hi.1 + margin - y0) / resolution).ceil().max(1.0) as usize;
    GridMeta::new(w, h, resolution, Pose2::new(x0, y0, 0.0))
}

/// Probability of occupancy per cell, read fast: a lookup table over the clamped log-odds
/// range, `unknown` for never-observed cells. Matching reads this, never the sigmoid.
#[derive(Clone, Debug)]
pub struct ProbabilityView {
    pub meta: GridMeta,
    /// Row-major, row 0 at the bottom, as `ogm::Grid`.
    pub prob: Vec<f32>,
}

impl ProbabilityView {
    pub fn from_grid(grid: &LogOddsGrid, unknown: f32) -> ProbabilityView {
        let prob = grid
            .logodds()
            .data()
            .iter()
            .zip(grid.observed().data())
            .map(|(&l, &o)| {
                if o {
                    (1.0 / (1.0 + (-l).exp())).max(unknown)
                } else {
                    unknown
                }
            })
            .collect();
        ProbabilityView {
            meta: *grid.meta(),
            prob,
        }
    }

    /// Probability of the cell at integer coordinates; `outside` beyond the grid.
    #[inline]
    pub fn at(&self, ix: i64, iy: i64, outside: f32) -> f32 {
        if ix < 0 || iy < 0 || ix >= self.meta.width as i64 || iy >= self.meta.height as i64 {
            outside
        } else {
            self.prob[iy as usize * self.meta.width + ix as usize]
        }
    }

    /// Bilinear interpolation between cell centres at continuous grid coordinates, with the
    /// gradient in grid units (d/dgx, d/dgy).
    #[inline]
    pub fn interpolate(&self, gx: f64, gy: f64, outside: f32) -> (f64, f64, f64) {
        let (fx, fy) = (gx - 0.5, gy - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = (fx - x0, fy - y0);
        let (ix, iy) = (x0 as i64, y0 as i64);
        let p00 = self.at(ix, iy, outside) as f64;
        let p10 = self.at(ix + 1, iy, outside) as f64;
        let p01 = self.at(ix, iy + 1, outside) as f64;
        let p11 = self.at(ix + 1, iy + 1, outside) as f64;
        let v = p00 * (1.0 - tx) * (1.0 - ty)
            + p10 * tx * (1.0 - ty)
            + p01 * (1.0 - tx) * ty
            + p11 * tx * ty;
        let dx = (p10 - p00) * (1.0 - ty) + (p11 - p01) * ty;
        let dy = (p01 - p00) * (1.0 - tx) + (p11 - p10) * tx;
        (v, dx, dy)
    }
}

/// A submap: scans inserted in the local frame at their local poses. The grid grows (by
/// re-inserting its scans into a larger grid) when a scan reaches past its edge.
#[derive(Clone, Debug)]
pub struct Submap {
    /// Local pose of the first scan: the submap's frame.
    pub local_pose: Pose2,
    grid: LogOddsGrid,
    params: LogOddsParams,
    margin: f64,
    scans: Vec<(Pose2, ScanPoints)>,
    view: Option<ProbabilityView>,
    unknown: f32,
    pub finished: bool,
}

impl Submap {
    pub fn new(
        local_pose: Pose2,
        resolution: f64,
        params: LogOddsParams,
        margin: f64,
        unknown: f32,
    ) -> Submap {
        let meta = meta_covering(
            (local_pose.x, local_pose.y),
            (local_pose.x, local_pose.y),
            margin,
            resolution,
        );
        Submap {
            local_pose,
            grid: LogOddsGrid::new(meta, params),
            params,
            margin,
            scans: Vec::new(),
            view: None,
            unknown,
            finished: false,
        }
    }

    pub fn num_scans(&self) -> usize {
        self.scans.len()
    }

    pub fn grid(&self) -> &LogOddsGrid {
        &self.grid
    }

    /// Insert a scan at its local `world_from_sensor` pose.
    pub fn insert(&mut self, pose: Pose2, points: ScanPoints) {
        let (lo, hi) = points.bounds(&pose);
        let m = *self.grid.meta();
        let res = m.resolution;
        let (gx0, gy0) = (m.origin.x, m.origin.y);
        let (gx1, gy1) = (gx0 + m.width as f64 * res, gy0 + m.height as f64 * res);
        if lo.0 < gx0 || lo.1 < gy0 || hi.0 >= gx1 || hi.1 >= gy1 {
            let meta = meta_covering(
                (lo.0.min(gx0 + self.margin), lo.1.min(gy0 + self.margin)),
                (hi.0.max(gx1 - self.margin), hi.1.max(gy1 - self.margin)),
                self.margin,
                res,
            );
            let mut grid = LogOddsGrid::new(meta, self.params);
            for (p, s) in &self.scans {
                insert_points(&mut grid, p, s);
            }
            self.grid = grid;
        }
        insert_points(&mut self.grid, &pose, &points);
        self.scans.push((pose, points));
        self.view = None;
    }

    /// Probability view for matching (cached until the next insertion).
    pub fn view(&mut self) -> &ProbabilityView {
        let (grid, unknown) = (&self.grid, self.unknown);
        self.view
            .get_or_insert_with(|| ProbabilityView::from_grid(grid, unknown))
    }

    /// The cached view, if computed since the last insertion.
    pub fn cached_view(&self) -> Option<&ProbabilityView> {
        self.view.as_ref()
    }

    /// Mark finished and drop the scan copies (the grid no longer changes).
    pub fn finish(&mut self) {
        self.finished = true;
        self.scans = Vec::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn submap_grows_and_keeps_earlier_scans() {
        let mut s = Submap::new(Pose2::default(), 0.1, LogOddsParams::default(), 1.0, 0.1);
        let pts = ScanPoints {
            hits: vec![(2.0, 0.0)],
            misses: vec![],
        };
        s.insert(Pose2::default(), pts.clone());
        let w0 = s.grid().meta().width;
        s.insert(Pose2::new(10.0, 0.0, 0.0), pts);
        assert!(s.grid().meta().width > w0 + 90);
        let v = s.view().clone();
        let (ix, iy) = v.meta.world_to_cell_unbounded(2.05, 0.05);
        let (jx, jy) = v.meta.world_to_cell_unbounded(12.05, 0.05);
        assert!(v.at(ix, iy, 0.0) > 0.54 && v.at(jx, jy, 0.0) > 0.54);
        let (kx, ky) = v.meta.world_to_cell_unbounded(1.05, 0.05);
        assert!(v.at(kx, ky, 0.0) < 0.5);
    }

    #[test]
    fn no_return_beams_clear_but_never_hit() {
        let scan = crate::LaserScan {
            ranges: vec![81.83, 3.0],
            angle_min: 0.0,
            angle_increment: std::f64::consts::FRAC_PI_2,
            range_max: 81.83,
            timestamp: 0.0,
            odom: Pose2::default(),
        };
        let p = ScanPoints::from_scan(&scan, 0.0, 30.0, 5.0);
        assert_eq!(p.hits.len(), 1);
        assert!((p.hits[0].1 - 3.0).abs() < 1e-9);
        assert_eq!(p.misses, vec![(5.0, 0.0)]);
        assert_eq!(
            voxel_filter(&[(0.01, 0.0), (0.02, 0.0), (0.3, 0.0)], 0.1).len(),
            2
        );
    }

    #[test]
    fn interpolation_is_exact_on_a_linear_field() {
        let meta = GridMeta::new(4, 4, 1.0, Pose2::default());
        let prob = (0..16)
            .map(|i| (i % 4) as f32 * 0.1 + (i / 4) as f32 * 0.01)
            .collect();
        let v = ProbabilityView { meta, prob };
        let (p, dx, dy) = v.interpolate(1.75, 2.25, 0.0);
        assert!((p - (1.25 * 0.1 + 1.75 * 0.01)).abs() < 1e-6);
        assert!((dx - 0.1).abs() < 1e-6 && (dy - 0.01).abs() < 1e-6);
    }
}
