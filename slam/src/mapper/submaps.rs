//! Submap bookkeeping: a new submap every `num_range_data` scans, two active at a time, the
//! oldest finished (and made searchable by branch and bound) once it holds twice that many.
use ogm::Pose2;

use super::{Mapper2d, SubmapEntry};
use crate::bnb::PrecomputedGrids;
use crate::submap::{ScanPoints, Submap};

impl Mapper2d {
    /// Insert the scan at `local` into the active submaps (starting a new one when due);
    /// returns the id the scan's node gets.
    pub(super) fn add_to_submaps(&mut self, local: &Pose2, points: &ScanPoints) -> usize {
        let cfg = &self.cfg;
        let local = *local;
        // Submap bookkeeping: a new submap every num_range_data scans, two active at a time.
        let need_new = match self.active.last() {
            None => true,
            Some(&s) => self.submaps[s].submap.num_scans() >= cfg.num_range_data,
        };
        if need_new {
            let submap = Submap::new(
                local,
                cfg.resolution,
                cfg.logodds(),
                cfg.max_free_ray.max(2.0) + 1.0,
                cfg.min_probability as f32,
            );
            self.submaps.push(SubmapEntry {
                submap,
                global: self.global_from_local.compose(&local),
                grids: None,
                nodes: Vec::new(),
            });
            self.active.push(self.submaps.len() - 1);
            self.stats.submaps += 1;
        }
        let id = self.nodes.len();
        for &s in &self.active {
            let e = &mut self.submaps[s];
            e.submap.insert(local, points.clone());
            e.nodes.push(id);
            let rel = e.submap.local_pose.inverse().compose(&local);
            self.constraints.push((s, id, rel, false));
        }
        id
    }

    /// Finish the oldest active submap once it is full; returns its index.
    pub(super) fn finish_full_submap(&mut self) -> Option<usize> {
        let cfg = &self.cfg;
        let mut finished = None;
        if let Some(&s) = self.active.first()
            && self.submaps[s].submap.num_scans() >= 2 * cfg.num_range_data
        {
            self.finish_submap(s);
            self.active.remove(0);
            finished = Some(s);
        }
        finished
    }

    fn finish_submap(&mut self, s: usize) {
        let depth = self.cfg.loop_closure.search.branch_and_bound_depth;
        let e = &mut self.submaps[s];
        e.grids = Some(PrecomputedGrids::new(e.submap.view(), depth));
        e.submap.finish();
    }
}
