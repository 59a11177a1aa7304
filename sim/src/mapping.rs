//! Observed-map building: log-odds fusion (Cartographer-style) or PseudoSLAM's overwrite, with
//! running counters so coverage and newly observed cells cost nothing per step.

use ogm::{Cell, GridMeta, TrinaryGrid, logit, sigmoid};

use crate::config::{MapConfig, MapUpdate};

/// Value stored by overwrite mode (any |l| above the thresholds' logits works).
const OVERWRITE_L: f32 = 8.0;

/// Per-cell state the update reads and writes together, in one cache line access: the
/// log-odds and the scan stamp (log-odds mode: the last scan that updated the cell; any mode:
/// non-zero ⇒ observed, so the observed flags are read only for cells with stamp 0).
#[derive(Clone, Copy, Debug, Default)]
struct CellState {
    l: f32,
    stamp: u32,
}

#[derive(Clone, Debug)]
pub struct MapBuilder {
    meta: GridMeta,
    mode: MapUpdate,
    l_hit: f32,
    l_miss: f32,
    l_min: f32,
    l_max: f32,
    cells: Vec<CellState>,
    observed: Vec<bool>,
    /// Per cell, the number of scans inserted before the one that first observed it (the time
    /// channel: drift grows with time, so of two conflicting walls the earlier is nearer the
    /// truth). Meaningless where `observed` is false.
    first_scan: Vec<u32>,
    /// Scans inserted so far (not wrapped, unlike `scan_id`).
    n_scans: u32,
    scan_id: u32,
    n_observed: usize,
    n_observed_plan: usize,
    /// The trinary view, kept current by [`Self::observe`] so policies read it every step
    /// without a whole-map rebuild.
    grid: TrinaryGrid,
    /// The classification thresholds as log-odds (the same decision as [`ogm::Thresholds`] on
    /// probabilities, without a sigmoid per update).
    l_occupied: f64,
    l_free: f64,
}

impl MapBuilder {
    pub fn new(meta: GridMeta, cfg: &MapConfig) -> Self {
        MapBuilder {
            meta,
            mode: cfg.update,
            l_hit: logit(cfg.p_hit) as f32,
            l_miss: logit(cfg.p_miss) as f32,
            l_min: logit(cfg.p_min) as f32,
            l_max: logit(cfg.p_max) as f32,
            cells: vec![CellState::default(); meta.len()],
            observed: vec![false; meta.len()],
            first_scan: vec![0; meta.len()],
            n_scans: 0,
            scan_id: 0,
            n_observed: 0,
            n_observed_plan: 0,
            grid: TrinaryGrid::new(meta, Cell::Unknown),
            l_occupied: logit(cfg.occupied_threshold),
            l_free: logit(cfg.free_threshold),
        }
    }

    pub fn clear(&mut self) {
        self.cells
            .iter_mut()
            .for_each(|c| *c = CellState::default());
        self.observed.iter_mut().for_each(|o| *o = false);
        self.first_scan.iter_mut().for_each(|t| *t = 0);
        self.n_scans = 0;
        self.scan_id = 0;
        self.n_observed = 0;
        self.n_observed_plan = 0;
        self.grid
            .data_mut()
            .iter_mut()
            .for_each(|c| *c = Cell::Unknown);
    }

    pub fn meta(&self) -> &GridMeta {
        &self.meta
    }

    /// Cells observed at least once.
    pub fn n_observed(&self) -> usize {
        self.n_observed
    }

    /// Observed cells that are free space of the plan.
    pub fn n_observed_plan(&self) -> usize {
        self.n_observed_plan
    }

    pub fn observed(&self) -> &[bool] {
        &self.observed
    }

    pub fn begin_scan(&mut self) {
        self.n_scans = self.n_scans.saturating_add(1);
        self.scan_id = self.scan_id.wrapping_add(1);
        if self.scan_id == 0 {
            self.cells.iter_mut().for_each(|c| c.stamp = 0);
            self.scan_id = 1;
        }
    }

    /// Record an observation of cell (ix, iy): `occupied` or free. `plan_free` is the clean
    /// map's free mask, for the coverage counter. Out-of-grid cells are ignored.
    #[inline(always)]
    pub fn observe(&mut self, ix: i64, iy: i64, occupied: bool, plan_free: &[bool]) {
        if ix < 0 || iy < 0 || ix as usize >= self.meta.width || iy as usize >= self.meta.height {
            return;
        }
        let i = iy as usize * self.meta.width + ix as usize;
        let c = &mut self.cells[i];
        let (old, old_stamp) = (c.l, c.stamp);
        let new = match self.mode {
            MapUpdate::LogOdds => {
                if old_stamp == self.scan_id {
                    return;
                }
                c.stamp = self.scan_id;
                let d = if occupied { self.l_hit } else { self.l_miss };
                (old + d).clamp(self.l_min, self.l_max)
            }
            MapUpdate::Overwrite => {
                c.stamp = self.scan_id;
                if occupied { OVERWRITE_L } else { -OVERWRITE_L }
            }
        };
        c.l = new;
        let seen = old_stamp != 0 || self.observed[i];
        let class = self.classify(new);
        if !seen || class != self.classify(old) {
            self.grid.data_mut()[i] = class;
        }
        if !seen {
            self.observed[i] = true;
            self.first_scan[i] = self.n_scans.saturating_sub(1);
            self.n_observed += 1;
            if plan_free[i] {
                self.n_observed_plan += 1;
            }
        }
    }

    /// The trinary class of log-odds `l` (thresholds compared as log-odds).
    #[inline(always)]
    fn classify(&self, l: f32) -> Cell {
        let l = l as f64;
        if l > self.l_occupied {
            Cell::Occupied
        } else if l < self.l_free {
            Cell::Free
        } else {
            Cell::Unknown
        }
    }

    /// Insert one beam in continuous cell coordinates: free cells from `o` to `e`, and the end
    /// cell occupied when `hit`. Call [`Self::begin_scan`] once per scan, and insert all hits of a
    /// scan before its rays in log-odds mode (use [`Self::insert_scan`]).
    fn ray(&mut self, o: (f64, f64), e: (f64, f64), hit: bool, plan_free: &[bool]) {
        let end = (e.0.floor() as i64, e.1.floor() as i64);
        for c in ogm::ray_cells(o.0, o.1, e.0, e.1) {
            if hit && c == end {
                break;
            }
            self.observe(c.0, c.1, false, plan_free);
        }
    }

    /// One scan from world point `origin` to beam ends (world metres) with hit flags.
    /// Log-odds: hits first so a scan's own rays never erase its hits (Cartographer's order);
    /// overwrite: rays first, then hits, so within a scan the walls win.
    pub fn insert_scan(
        &mut self,
        origin: [f64; 2],
        ends: &[[f64; 2]],
        hits: &[bool],
        plan_free: &[bool],
    ) {
        self.begin_scan();
        let (ox, oy, r) = (self.meta.origin.x, self.meta.origin.y, self.meta.resolution);
        let g = |p: [f64; 2]| ((p[0] - ox) / r, (p[1] - oy) / r);
        let o = g(origin);
        let hit_cell = |p: [f64; 2]| {
            let e = g(p);
            (e.0.floor() as i64, e.1.floor() as i64)
        };
        if self.mode == MapUpdate::LogOdds {
            for (e, &h) in ends.iter().zip(hits) {
                if h {
                    let c = hit_cell(*e);
                    self.observe(c.0, c.1, true, plan_free);
                }
            }
        }
        for (e, &h) in ends.iter().zip(hits) {
            self.ray(o, g(*e), h, plan_free);
        }
        if self.mode == MapUpdate::Overwrite {
            for (e, &h) in ends.iter().zip(hits) {
                if h {
                    let c = hit_cell(*e);
                    self.observe(c.0, c.1, true, plan_free);
                }
            }
        }
    }

    pub fn cell(&self, i: usize) -> Cell {
        self.grid.data()[i]
    }

    /// The current trinary map (updated incrementally; no copy).
    pub fn trinary(&self) -> &TrinaryGrid {
        &self.grid
    }

    /// Trinary export (a copy of [`Self::trinary`]).
    pub fn to_trinary(&self) -> TrinaryGrid {
        self.grid.clone()
    }

    /// Scans inserted so far.
    pub fn n_scans(&self) -> u32 {
        self.n_scans
    }

    /// The time channel: when each cell was first observed, as a fraction of the run so far
    /// (0 = the first scan, 1 = the last), NaN where never observed. The same convention as
    /// `slam`'s mapper, so a model sees the same channel from either.
    pub fn first_seen(&self) -> ogm::ProbGrid {
        let data = self
            .first_scan
            .iter()
            .zip(&self.observed)
            .map(|(&t, &o)| {
                if o {
                    ogm::scan_fraction(t, self.n_scans)
                } else {
                    f32::NAN
                }
            })
            .collect();
        ogm::ProbGrid::from_vec(self.meta, data)
            .unwrap_or_else(|| ogm::ProbGrid::new(self.meta, f32::NAN))
    }

    /// Occupancy probabilities (NaN where never observed).
    pub fn probabilities(&self) -> ogm::ProbGrid {
        let data = self
            .cells
            .iter()
            .zip(&self.observed)
            .map(|(c, &o)| {
                if o {
                    sigmoid(c.l as f64) as f32
                } else {
                    f32::NAN
                }
            })
            .collect();
        ogm::ProbGrid::from_vec(self.meta, data)
            .unwrap_or_else(|| ogm::ProbGrid::new(self.meta, f32::NAN))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ogm::Pose2;

    fn cfg(update: MapUpdate) -> MapConfig {
        MapConfig {
            update,
            p_hit: 0.55,
            p_miss: 0.49,
            p_min: 0.1,
            p_max: 0.9,
            occupied_threshold: 0.5,
            free_threshold: 0.5,
        }
    }

    #[test]
    fn log_odds_one_scan_marks_ray_free_and_hit_occupied() {
        let meta = GridMeta::new(10, 3, 0.1, Pose2::default());
        let plan = vec![true; 30];
        let mut m = MapBuilder::new(meta, &cfg(MapUpdate::LogOdds));
        m.insert_scan([0.05, 0.15], &[[0.55, 0.15]], &[true], &plan);
        let t = m.to_trinary();
        for ix in 0..5 {
            assert_eq!(t.get(ix, 1), Some(&Cell::Free));
        }
        assert_eq!(t.get(5, 1), Some(&Cell::Occupied));
        assert_eq!(t.get(6, 1), Some(&Cell::Unknown));
        assert_eq!(m.n_observed(), 6);
        // Five misses (−0.04 each) do not cancel one hit (+0.2), six do.
        for _ in 0..6 {
            m.insert_scan([0.05, 0.15], &[[0.95, 0.15]], &[false], &plan);
        }
        assert_eq!(m.to_trinary().get(5, 1), Some(&Cell::Free));
    }

    #[test]
    fn overwrite_takes_the_latest_value() {
        let meta = GridMeta::new(10, 3, 0.1, Pose2::default());
        let plan = vec![false; 30];
        let mut m = MapBuilder::new(meta, &cfg(MapUpdate::Overwrite));
        m.insert_scan([0.05, 0.15], &[[0.55, 0.15]], &[true], &plan);
        m.insert_scan([0.05, 0.15], &[[0.95, 0.15]], &[false], &plan);
        assert_eq!(m.to_trinary().get(5, 1), Some(&Cell::Free));
        assert_eq!(m.n_observed_plan(), 0);
    }

    #[test]
    fn incremental_trinary_matches_classifying_the_probabilities() {
        let meta = GridMeta::new(40, 40, 0.1, Pose2::default());
        let plan = vec![true; meta.len()];
        let mut c = cfg(MapUpdate::LogOdds);
        c.occupied_threshold = 0.65;
        c.free_threshold = 0.196;
        let mut m = MapBuilder::new(meta, &c);
        let th = ogm::Thresholds {
            occupied: 0.65,
            free: 0.196,
        };
        for k in 0..200 {
            let a = k as f64 * 0.37;
            let r = 0.5 + (k % 17) as f64 * 0.2;
            let end = [2.0 + r * a.cos(), 2.0 + r * a.sin()];
            m.insert_scan([2.0, 2.0], &[end], &[k % 3 != 0], &plan);
        }
        let probs = m.probabilities();
        let mut n = [0usize; 3];
        for (i, p) in probs.data().iter().enumerate() {
            let want = th.classify(*p as f64);
            assert_eq!(m.cell(i), want, "cell {i} p {p}");
            n[want as usize] += 1;
        }
        assert!(n.iter().all(|&k| k > 0), "all three classes occur: {n:?}");
        assert_eq!(m.to_trinary().data(), m.trinary().data());
    }

    #[test]
    fn first_seen_matches_the_log_odds_grid_of_the_same_scans() {
        let meta = GridMeta::new(40, 40, 0.1, Pose2::default());
        let plan = vec![true; meta.len()];
        let c = cfg(MapUpdate::LogOdds);
        let mut m = MapBuilder::new(meta, &c);
        let mut g = ogm::LogOddsGrid::new(
            meta,
            ogm::LogOddsParams {
                p_hit: c.p_hit,
                p_miss: c.p_miss,
                p_min: c.p_min,
                p_max: c.p_max,
            },
        );
        for k in 0..60 {
            let a = k as f64 * 0.37;
            let r = 0.5 + (k % 17) as f64 * 0.2;
            let o = [2.0 + 0.01 * k as f64, 2.0];
            let end = [o[0] + r * a.cos(), o[1] + r * a.sin()];
            m.insert_scan(o, &[end], &[k % 3 != 0], &plan);
            g.insert_scan((o[0], o[1]), &[(end[0], end[1])], &[k % 3 != 0]);
        }
        let (a, b) = (m.first_seen(), g.first_seen());
        let mut seen = 0;
        for (x, y) in a.data().iter().zip(b.data()) {
            assert!(
                x.is_nan() == y.is_nan() && (x.is_nan() || x == y),
                "{x} vs {y}"
            );
            seen += !x.is_nan() as usize;
        }
        assert!(seen > 100, "{seen} cells observed");
        assert!(
            a.data().iter().any(|&t| t > 0.9),
            "late cells reach the end of the run"
        );
    }
}
