use crate::{Cell, Grid, GridMeta, ProbGrid, Thresholds, TrinaryGrid, ray_cells};

pub fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

/// The time channel's value of a cell first observed in scan `first` (0-based) of a run of
/// `n_scans`: 0 for the first scan, 1 for the last ([`LogOddsGrid::first_seen`] and the
/// simulator's map builder share it, so both make the same channel).
pub fn scan_fraction(first: u32, n_scans: u32) -> f32 {
    first as f32 / n_scans.saturating_sub(1).max(1) as f32
}

pub fn sigmoid(l: f64) -> f64 {
    1.0 / (1.0 + (-l).exp())
}

/// Parameters of the log-odds update. Defaults are Cartographer 2-D's: `hit_probability 0.55`
/// (+0.2007), `miss_probability 0.49` (−0.0400), probabilities clamped to
/// `[kMinProbability, kMaxProbability] = [0.1, 0.9]` (±2.197): about five misses cancel a hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOddsParams {
    pub p_hit: f64,
    pub p_miss: f64,
    pub p_min: f64,
    pub p_max: f64,
}

impl Default for LogOddsParams {
    fn default() -> Self {
        LogOddsParams {
            p_hit: 0.55,
            p_miss: 0.49,
            p_min: 0.1,
            p_max: 0.9,
        }
    }
}

/// A log-odds occupancy grid with an "observed" flag per cell.
///
/// Each scan updates every cell at most once (Cartographer's rule): hits first, then the cells
/// the rays cross, so one scan's free rays never erase its own hits.
#[derive(Clone, Debug)]
pub struct LogOddsGrid {
    logodds: Grid<f32>,
    observed: Grid<bool>,
    /// Scans begun before the one that first observed each cell (the time channel).
    first_scan: Vec<u32>,
    /// Scans begun so far (not wrapped, unlike `scan_id`).
    n_scans: u32,
    touched: Vec<u32>,
    scan_id: u32,
    l_hit: f32,
    l_miss: f32,
    l_min: f32,
    l_max: f32,
}

impl LogOddsGrid {
    pub fn new(meta: GridMeta, params: LogOddsParams) -> Self {
        LogOddsGrid {
            logodds: Grid::new(meta, 0.0),
            observed: Grid::new(meta, false),
            first_scan: vec![0; meta.len()],
            n_scans: 0,
            touched: vec![0; meta.len()],
            scan_id: 0,
            l_hit: logit(params.p_hit) as f32,
            l_miss: logit(params.p_miss) as f32,
            l_min: logit(params.p_min) as f32,
            l_max: logit(params.p_max) as f32,
        }
    }

    pub fn meta(&self) -> &GridMeta {
        self.logodds.meta()
    }

    pub fn logodds(&self) -> &Grid<f32> {
        &self.logodds
    }

    pub fn observed(&self) -> &Grid<bool> {
        &self.observed
    }

    /// Start a new scan: cells may be updated once more.
    pub fn begin_scan(&mut self) {
        self.n_scans = self.n_scans.saturating_add(1);
        self.scan_id = self.scan_id.wrapping_add(1);
        if self.scan_id == 0 {
            self.touched.iter_mut().for_each(|t| *t = 0);
            self.scan_id = 1;
        }
    }

    fn update(&mut self, ix: i64, iy: i64, delta: f32) {
        let Some((x, y)) = self.meta().checked(ix, iy) else {
            return;
        };
        let i = self.meta().index(x, y);
        if self.touched[i] == self.scan_id {
            return;
        }
        self.touched[i] = self.scan_id;
        let l = &mut self.logodds.data_mut()[i];
        *l = (*l + delta).clamp(self.l_min, self.l_max);
        let seen = &mut self.observed.data_mut()[i];
        if !*seen {
            *seen = true;
            self.first_scan[i] = self.n_scans.saturating_sub(1);
        }
    }

    /// Scans inserted so far.
    pub fn n_scans(&self) -> u32 {
        self.n_scans
    }

    /// The time channel ([`crate::io::encode_time_png`]): when each cell was first observed,
    /// as a fraction of the scans inserted (0 = the first, 1 = the last), NaN where never.
    /// Scans must be inserted in the order they were recorded.
    pub fn first_seen(&self) -> ProbGrid {
        let mut t = Grid::new(*self.meta(), f32::NAN);
        for ((v, &f), &o) in t
            .data_mut()
            .iter_mut()
            .zip(&self.first_scan)
            .zip(self.observed.data())
        {
            if o {
                *v = scan_fraction(f, self.n_scans);
            }
        }
        t
    }

    /// One scan from `origin` (world metres) to beam end points; `hit[k]` says whether end point
    /// `k` is a return (occupied) or a free ray end (max range / no return).
    pub fn insert_scan(&mut self, origin: (f64, f64), ends: &[(f64, f64)], hit: &[bool]) {
        self.begin_scan();
        let meta = *self.meta();
        let o = meta.world_to_grid(origin.0, origin.1);
        let mut grid_ends = Vec::with_capacity(ends.len());
        for (k, &(x, y)) in ends.iter().enumerate() {
            let e = meta.world_to_grid(x, y);
            if hit.get(k).copied().unwrap_or(false) {
                self.update(e.0.floor() as i64, e.1.floor() as i64, self.l_hit);
            }
            grid_ends.push(e);
        }
        for (k, e) in grid_ends.into_iter().enumerate() {
            let is_hit = hit.get(k).copied().unwrap_or(false);
            let end_cell = (e.0.floor() as i64, e.1.floor() as i64);
            for c in ray_cells(o.0, o.1, e.0, e.1) {
                if is_hit && c == end_cell {
                    break;
                }
                self.update(c.0, c.1, self.l_miss);
            }
        }
    }

    /// Occupancy probabilities, NaN where never observed.
    pub fn probabilities(&self) -> ProbGrid {
        let mut p = self.logodds.map(|&l| sigmoid(l as f64) as f32);
        for (v, &o) in p.data_mut().iter_mut().zip(self.observed.data()) {
            if !o {
                *v = f32::NAN;
            }
        }
        p
    }

    /// Trinary export with map_server thresholds.
    pub fn to_trinary(&self, thresholds: &Thresholds) -> TrinaryGrid {
        let mut g = Grid::new(*self.meta(), Cell::Unknown);
        for ((c, &l), &o) in g
            .data_mut()
            .iter_mut()
            .zip(self.logodds.data())
            .zip(self.observed.data())
        {
            if o {
                *c = thresholds.classify(sigmoid(l as f64));
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Pose2;

    #[test]
    fn repeated_scans_converge_hits_occupied_and_rays_free() {
        let meta = GridMeta::new(20, 5, 0.1, Pose2::default());
        let mut g = LogOddsGrid::new(meta, LogOddsParams::default());
        // A miss is −0.04: free (p < 0.196, l < −1.41) needs 36 scans.
        for _ in 0..40 {
            g.insert_scan((0.05, 0.25), &[(1.55, 0.25)], &[true]);
        }
        let t = g.to_trinary(&Thresholds::default());
        assert_eq!(t.get(15, 2), Some(&Cell::Occupied));
        for ix in 0..15 {
            assert_eq!(t.get(ix, 2), Some(&Cell::Free), "cell {ix}");
        }
        assert_eq!(t.get(16, 2), Some(&Cell::Unknown));
        assert_eq!(t.get(5, 0), Some(&Cell::Unknown));
        // Clamped at p_max.
        let p = g.probabilities();
        assert!((p.get(15, 2).copied().unwrap() - 0.9).abs() < 1e-4);
        assert!(p.get(5, 0).unwrap().is_nan());
    }

    #[test]
    fn one_scan_updates_a_cell_once() {
        let meta = GridMeta::new(10, 10, 1.0, Pose2::default());
        let mut g = LogOddsGrid::new(meta, LogOddsParams::default());
        // Two beams crossing the same cells: each cell counted once.
        g.insert_scan((0.5, 0.5), &[(5.5, 0.5), (5.5, 0.6)], &[false, false]);
        let l = g.logodds().get(3, 0).copied().unwrap();
        assert!((l as f64 - logit(0.49)).abs() < 1e-6);
    }

    #[test]
    fn first_seen_is_the_scan_order_of_first_observation() {
        let meta = GridMeta::new(20, 3, 0.1, Default::default());
        let mut g = LogOddsGrid::new(meta, LogOddsParams::default());
        // Three scans from the left edge, each reaching 0.5 m further; the first is seen again.
        for k in 0..3 {
            g.insert_scan((0.05, 0.15), &[(0.55 + 0.5 * k as f64, 0.15)], &[true]);
        }
        g.insert_scan((0.05, 0.15), &[(0.35, 0.15)], &[false]);
        let t = g.first_seen();
        assert_eq!(g.n_scans(), 4);
        assert_eq!(t.get(0, 1), Some(&0.0));
        assert_eq!(t.get(5, 1), Some(&0.0), "first scan's hit");
        assert!(
            (t.get(8, 1).unwrap() - 1.0 / 3.0).abs() < 1e-6,
            "second scan"
        );
        assert!(
            (t.get(15, 1).unwrap() - 2.0 / 3.0).abs() < 1e-6,
            "third scan"
        );
        assert!(t.get(19, 1).unwrap().is_nan(), "never observed");
    }
}
