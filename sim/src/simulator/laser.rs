//! The laser: beams cast in the exact (segment) or pixel world, the sensor errors applied to
//! them, and the scans inserted into the episode's maps.
use super::*;

impl Simulator {
    /// The true laser scan at `pose` (no noise, glass opaque, no map update).
    pub fn laser_scan(&self, pose: &Pose2) -> Scan {
        let n = self.beam_offsets.len();
        let mut scan = Scan {
            angles: Vec::with_capacity(n),
            ranges: Vec::with_capacity(n),
            hits: Vec::with_capacity(n),
        };
        let res = self.world.meta().resolution;
        let fresh;
        let dirs = match self.dirs.find(pose.yaw) {
            Some(d) => d,
            None => {
                fresh = directions(pose.yaw, &self.beam_offsets);
                &fresh
            }
        };
        let (col, row) = self.pixel_of(pose);
        for (k, &a) in self.beam_offsets.iter().enumerate() {
            let [s, c] = dirs[k];
            let (r, hit) = match self.world.engine() {
                Engine::Exact => {
                    match self
                        .world
                        .index()
                        .cast([pose.x, pose.y], [c, s], 0.0, self.range, |_| false)
                    {
                        Some(h) => (h.t, true),
                        None => (self.range, false),
                    }
                }
                Engine::Pseudoslam => match self.pixel_beam(col, row, s, c) {
                    (last, true) => (last as f64 * res, true),
                    (_, false) => (self.range, false),
                },
            };
            scan.angles.push(-a);
            scan.ranges.push(r);
            scan.hits.push(hit);
        }
        scan
    }

    fn pixel_of(&self, pose: &Pose2) -> (f64, f64) {
        let (gx, gy) = self.world.meta().world_to_grid(pose.x, pose.y);
        (gx - 0.5, gy - 0.5)
    }

    /// PseudoSLAM beam with direction (sin φ, cos φ) = (s, c): samples at integer radii,
    /// rounded; returns the index of the last sample and whether it is an obstacle (an
    /// obstacle at r = 0 counts as none, as in the original's argmax).
    fn pixel_beam(&self, col: f64, row: f64, s: f64, c: f64) -> (usize, bool) {
        match &self.pix {
            Some(p) if p.in_zone(col, row, self.range_px) => p.cast(col, row, s, c, self.range_px),
            _ => grid_beam_checked(&self.world, col, row, s, c, self.range_px),
        }
    }

    /// One scan at the current poses into both maps.
    pub(super) fn scan(&mut self) {
        match self.world.engine() {
            Engine::Exact => self.scan_exact(),
            Engine::Pseudoslam => self.scan_grid(),
        }
    }

    /// The pose the erroneous map registers this scan with: the drifting estimate, plus
    /// PseudoSLAM's independent per-scan registration error.
    fn scan_pose(&mut self) -> Pose2 {
        let p = &self.params;
        if p.pseudo_reg_linear_px == 0.0 && p.pseudo_reg_angular == 0.0 {
            return self.est_pose;
        }
        let res = self.world.meta().resolution;
        let ex = normal(&mut self.rng) * p.pseudo_reg_linear_px * res;
        let ey = normal(&mut self.rng) * p.pseudo_reg_linear_px * res;
        let et = normal(&mut self.rng) * p.pseudo_reg_angular;
        self.est_pose.compose(&Pose2::new(ex, ey, et))
    }

    fn beam_shift(&mut self) -> f64 {
        let s = self.params.pseudo_beam_sigma_px;
        if s == 0.0 {
            0.0
        } else {
            (normal(&mut self.rng) * s).round_ties_even()
        }
    }

    fn scan_exact(&mut self) {
        let mut ends = std::mem::take(&mut self.scratch_ends);
        let mut hits = std::mem::take(&mut self.scratch_hits);
        let mut err_ends = std::mem::take(&mut self.scratch_err_ends);
        let mut err_hits = std::mem::take(&mut self.scratch_err_hits);
        ends.clear();
        hits.clear();
        err_ends.clear();
        err_hits.clear();
        let t = self.true_pose;
        let with_err = self.err_map.is_some() || !self.params.is_error_free();
        let sp = if with_err { self.scan_pose() } else { t };
        let res = self.world.meta().resolution;
        let mut err_origins_shift = std::mem::take(&mut self.scratch_shifts);
        err_origins_shift.clear();
        let dir_j = self.dirs.index(t.yaw, &self.beam_offsets);
        for k in 0..self.beam_offsets.len() {
            let [sin_phi, cos_phi] = self.dirs.table(dir_j)[k];
            let d = [cos_phi, sin_phi];
            let first = self
                .world
                .index()
                .cast([t.x, t.y], d, 0.0, self.range, |_| false);
            let (r, hit) = first.map_or((self.range, false), |h| (h.t, true));
            ends.push([t.x + d[0] * r, t.y + d[1] * r]);
            hits.push(hit);
            if !with_err {
                continue;
            }
            // Accidental observations: glass transmits near-normal beams.
            let (mut er, mut ehit) = (r, hit);
            let mut cur = first;
            let mut passes = 0;
            while let Some(h) = cur {
                if passes >= 8 || !self.transmits(h, [t.x, t.y], d) {
                    break;
                }
                passes += 1;
                let seg = h.segment;
                cur = self
                    .world
                    .index()
                    .cast([t.x, t.y], d, h.t, self.range, |j| j == seg);
                (er, ehit) = cur.map_or((self.range, false), |h| (h.t, true));
            }
            if let Some(pt) = first_walker_hit(
                &self.walkers,
                self.params.people_radius_m,
                self.steps as f64 * ACTION_S,
                [t.x, t.y],
                d,
                er,
            ) {
                (er, ehit) = (pt, true);
            }
            let Some((mr, mhit)) = self.params.measure(er, ehit, self.range, &mut self.rng) else {
                continue;
            };
            let (bx, by) = self.beam_local[k];
            let (lx, ly) = (by * mr, bx * mr);
            let e = sp.transform(lx, ly);
            let shift = self.beam_shift() * res;
            err_origins_shift.push(shift);
            err_ends.push([e.0 + shift, e.1 + shift]);
            err_hits.push(mhit);
        }
        if with_err {
            self.ensure_err_map();
        }
        let plan_free = self.world.plan_free();
        self.ef_map.insert_scan([t.x, t.y], &ends, &hits, plan_free);
        if with_err && let Some(m) = self.err_map.as_mut() {
            {
                if err_origins_shift.iter().all(|&s| s == 0.0) {
                    m.insert_scan([sp.x, sp.y], &err_ends, &err_hits, plan_free);
                } else {
                    // Per-beam diagonal offsets move the beam's origin too.
                    m.begin_scan();
                    for (k, e) in err_ends.iter().enumerate() {
                        let s = err_origins_shift[k];
                        insert_single(m, [sp.x + s, sp.y + s], *e, err_hits[k], plan_free);
                    }
                }
            }
        }
        self.scratch_ends = ends;
        self.scratch_hits = hits;
        self.scratch_err_ends = err_ends;
        self.scratch_err_hits = err_hits;
        self.scratch_shifts = err_origins_shift;
    }

    /// Does the beam from `o` along `d` pass the segment of `h`: an open door, or glass near
    /// normal incidence with the episode's pass probability?
    fn transmits(&mut self, h: RayHit, o: [f64; 2], d: [f64; 2]) -> bool {
        let s = self.world.segments()[h.segment];
        let p = [o[0] + d[0] * h.t, o[1] + d[1] * h.t];
        if in_opening(&self.doors, h.segment, &s, p) {
            return true;
        }
        if !self.glass[h.segment] || self.params.glass_pass_prob == 0.0 {
            return false;
        }
        let (ex, ey) = (s.b[0] - s.a[0], s.b[1] - s.a[1]);
        let cos_inc = (d[0] * ey - d[1] * ex).abs() / ex.hypot(ey);
        cos_inc >= self.params.glass_cos_incidence
            && self.rng.random_bool(self.params.glass_pass_prob)
    }

    fn scan_grid(&mut self) {
        let mut samples = std::mem::take(&mut self.scratch_samples);
        let t = self.true_pose;
        let (col, row) = self.pixel_of(&t);
        let with_err = self.err_map.is_some() || !self.params.is_error_free();
        let sp = if with_err { self.scan_pose() } else { t };
        // true → estimated frame, applied to cell centres
        let est_from_true = sp.compose(&t.inverse());
        let identity = sp == t;
        let meta = *self.world.meta();
        let plan_free = self.world.plan_free();
        self.ef_map.begin_scan();
        if let Some(m) = self.err_map.as_mut() {
            m.begin_scan();
        }
        let log_odds = self.cfg.map.update == crate::config::MapUpdate::LogOdds;
        let dir_j = self.dirs.index(t.yaw, &self.beam_offsets);
        let in_zone = self
            .pix
            .as_ref()
            .is_some_and(|p| p.in_zone(col, row, self.range_px));
        // Seen free cells around the robot: fast-path beams start walking beyond them.
        let first = match &self.pix {
            Some(p) if in_zone && !log_odds => p.first_sample(col, row, self.range_px),
            _ => 0,
        };
        let mut memo = self.memo.begin(
            col,
            row,
            dir_j,
            self.dirs.yaw(dir_j),
            self.dirs.table(dir_j),
        );
        for k in 0..self.beam_offsets.len() {
            let [s, c] = self.dirs.table(dir_j)[k];
            // The per-beam offset is drawn before the beam is cast (casting draws nothing, so
            // the random stream is the original order).
            let shift = if with_err && self.params.pseudo_beam_sigma_px != 0.0 {
                round_half_even(normal(&mut self.rng) * self.params.pseudo_beam_sigma_px) as i64
            } else {
                0
            };
            let err_beam = with_err && (self.err_map.is_some() || shift != 0 || !identity);
            if !err_beam
                && !log_odds
                && in_zone
                && let Some(pix) = self.pix.as_mut()
            {
                // Only the error-free overwrite map takes this beam: cast and write in one pass,
                // skipping cells it has already seen (they hold the same ground truth), or skip
                // it whole when this position already cast the same direction.
                if let Some((ids, done, stamp)) = memo.as_mut() {
                    let id = ids[k] as usize;
                    if done[id] == *stamp {
                        continue;
                    }
                    done[id] = *stamp;
                }
                let ef = &mut self.ef_map;
                pix.cast_and_mark(col, row, s, c, first, self.range_px, |ix, iy, occ| {
                    ef.observe(ix, iy, occ, plan_free)
                });
                continue;
            }
            let (last, hit) = match &self.pix {
                Some(p) if in_zone => p.cast(col, row, s, c, self.range_px),
                _ => grid_beam_checked(&self.world, col, row, s, c, self.range_px),
            };
            samples.clear();
            for r in 0..=last {
                let rf = r as f64;
                let ix = round_half_even(col + c * rf) as i64;
                let iy = round_half_even(row + s * rf) as i64;
                samples.push((ix, iy, hit && r == last));
            }
            // The written value is the ground truth of the sample (PseudoSLAM writes world[true]).
            // Erroneous map first: it is cloned from the error-free map the first time the two
            // observations differ (before this beam enters the error-free map).
            if with_err {
                if self.err_map.is_none() && (shift != 0 || !identity) {
                    let mut m = self.ef_map.clone();
                    m.begin_scan();
                    self.err_map = Some(m);
                }
                if let Some(m) = self.err_map.as_mut() {
                    for &(ix, iy, _) in &samples {
                        let occ = self.world.is_occupied_cell(ix, iy);
                        let (mut ex, mut ey) = (ix + shift, iy + shift);
                        if !identity {
                            let (cx, cy) = meta.cell_center_f(ex as f64, ey as f64);
                            let (wx, wy) = est_from_true.transform(cx, cy);
                            let (gx, gy) = meta.world_to_grid(wx, wy);
                            // Nearest cell centre, as the original rounds pixel coordinates.
                            ex = round_half_even(gx - 0.5) as i64;
                            ey = round_half_even(gy - 0.5) as i64;
                        }
                        m.observe(ex, ey, occ, plan_free);
                    }
                }
            }
            if log_odds {
                for &(ix, iy, _) in samples.iter().filter(|s| s.2) {
                    self.ef_map.observe(ix, iy, true, plan_free);
                }
            }
            for &(ix, iy, _) in &samples {
                self.ef_map
                    .observe(ix, iy, self.world.is_occupied_cell(ix, iy), plan_free);
            }
        }
        self.scratch_samples = samples;
    }
}

/// [`Simulator::pixel_beam`] with bounds tests, for positions outside the padded zone.
fn grid_beam_checked(
    world: &World,
    col: f64,
    row: f64,
    s: f64,
    c: f64,
    range_px: usize,
) -> (usize, bool) {
    for r in 0..=range_px {
        let rf = r as f64;
        let ix = round_half_even(col + c * rf) as i64;
        let iy = round_half_even(row + s * rf) as i64;
        if world.meta().checked(ix, iy).is_none() {
            return (r.saturating_sub(1), false);
        }
        if r > 0 && world.is_occupied_cell(ix, iy) {
            return (r, true);
        }
    }
    (range_px, false)
}

/// One beam as its own ray (used when beams have different origins).
fn insert_single(m: &mut MapBuilder, o: [f64; 2], e: [f64; 2], hit: bool, plan_free: &[bool]) {
    let meta = *m.meta();
    let g = |p: [f64; 2]| {
        (
            (p[0] - meta.origin.x) / meta.resolution,
            (p[1] - meta.origin.y) / meta.resolution,
        )
    };
    let (go, ge) = (g(o), g(e));
    let end = (ge.0.floor() as i64, ge.1.floor() as i64);
    if hit {
        m.observe(end.0, end.1, true, plan_free);
    }
    for c in ogm::ray_cells(go.0, go.1, ge.0, ge.1) {
        if hit && c == end {
            break;
        }
        m.observe(c.0, c.1, false, plan_free);
    }
}

/// Continuous-cell helpers the simulator needs on [`ogm::GridMeta`].
trait MetaExt {
    fn cell_center_f(&self, ix: f64, iy: f64) -> (f64, f64);
}

impl MetaExt for ogm::GridMeta {
    fn cell_center_f(&self, ix: f64, iy: f64) -> (f64, f64) {
        self.origin
            .transform((ix + 0.5) * self.resolution, (iy + 0.5) * self.resolution)
    }
}
