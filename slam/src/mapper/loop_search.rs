//! Loop-closure search: which node–submap pairs are searched (distance gate, seeded sampling)
//! and the branch-and-bound match plus refinement of each.
use ogm::Pose2;
use rand::Rng;

use super::Mapper2d;
use crate::bnb::{BnbParams, match_bnb};
use crate::matcher::refine;

/// Loop-closure batches at least this large are searched on rayon's pool.
const PARALLEL_MIN_PAIRS: usize = 16;

impl Mapper2d {
    /// Search the new node `id` against the finished submaps, and every older node against the
    /// submap `finished` just now; accepted matches become loop constraints.
    pub(super) fn search_loops(&mut self, id: usize, finished: Option<usize>) {
        let cfg = self.cfg.clone();
        let candidates: Vec<usize> = self
            .submaps
            .iter()
            .enumerate()
            .filter(|(s, e)| e.grids.is_some() && !self.nodes[id].submaps.contains(s))
            .map(|(s, _)| s)
            .collect();
        // Pick the pairs first (distance gate and the seeded sampling, in a fixed order),
        // then search them in parallel: the constraints are the same as sequentially.
        let ratio = cfg.loop_closure.sampling_ratio;
        let mut pairs = Vec::new();
        for s in candidates {
            if let Some(guess) = self.loop_candidate(id, s, ratio) {
                pairs.push((id, s, guess));
            }
        }
        if let Some(s) = finished {
            for n in 0..id {
                if !self.nodes[n].submaps.contains(&s)
                    && let Some(guess) = self.loop_candidate(n, s, ratio)
                {
                    pairs.push((n, s, guess));
                }
            }
        }
        // Small batches (a new node against a few submaps) stay on this thread: waking
        // the pool costs more than it saves and its idle spinning burns CPU.
        let found: Vec<Option<(usize, usize, Pose2)>> = if pairs.len() >= PARALLEL_MIN_PAIRS {
            use rayon::prelude::*;
            pairs
                .par_iter()
                .map(|&(n, s, guess)| self.search_loop(n, s, &guess))
                .collect()
        } else {
            pairs
                .iter()
                .map(|&(n, s, guess)| self.search_loop(n, s, &guess))
                .collect()
        };
        for (n, s, rel) in found.into_iter().flatten() {
            self.constraints.push((s, n, rel, true));
            self.stats.loop_constraints += 1;
            self.loops_added += 1;
        }
    }

    /// Whether node `n` is searched in finished submap `s` (distance gate, then the seeded
    /// sampling); returns the search's guess, the node in the submap's local frame.
    fn loop_candidate(&mut self, n: usize, s: usize, ratio: f64) -> Option<(Pose2, f64)> {
        let lc = self.cfg.loop_closure;
        let entry = &self.submaps[s];
        let node = &self.nodes[n];
        let dist = (entry.global.x - node.global.x).hypot(entry.global.y - node.global.y);
        if dist > lc.max_constraint_distance {
            return None;
        }
        if ratio < 1.0 && self.rng.random::<f64>() >= ratio {
            return None;
        }
        entry.grids.as_ref()?;
        self.stats.loop_searches += 1;
        // The node in the submap's local frame, from the current global estimates.
        let guess = entry
            .submap
            .local_pose
            .compose(&entry.global.inverse().compose(&node.global));
        Some((guess, self.reach(n, s)))
    }

    /// How far (metres) node `n` can have drifted relative to submap `s`: the reach floor plus
    /// a fraction of the distance travelled between the submap's scans and the node, capped by
    /// the configured search window.
    fn reach(&self, n: usize, s: usize) -> f64 {
        let lc = &self.cfg.loop_closure;
        let window = lc.search.linear_search_window;
        let nodes = &self.submaps[s].nodes;
        let (Some(&first), Some(&last)) = (nodes.first(), nodes.last()) else {
            return window;
        };
        if lc.reach_floor <= 0.0 && lc.reach_per_metre <= 0.0 {
            return window;
        }
        let at = |k: usize| self.nodes[k].travelled;
        let between = if n > last {
            at(n) - at(last)
        } else if n < first {
            at(first) - at(n)
        } else {
            0.0
        };
        (lc.reach_floor + lc.reach_per_metre * between).min(window)
    }

    /// Branch and bound plus refinement of node `n` in finished submap `s`; returns
    /// `(n, s, submap_from_node)` when the match is accepted.
    fn search_loop(
        &self,
        n: usize,
        s: usize,
        &(guess, reach): &(Pose2, f64),
    ) -> Option<(usize, usize, Pose2)> {
        let lc = &self.cfg.loop_closure;
        let entry = &self.submaps[s];
        let node = &self.nodes[n];
        let grids = entry.grids.as_ref()?;
        let search = BnbParams {
            linear_search_window: reach,
            ..lc.search
        };
        let (found, _) = match_bnb(grids, &node.matching, &guess, &search, lc.min_score)?;
        let view = entry.submap.cached_view()?;
        let refined = refine(
            view,
            &node.matching,
            &found,
            &found,
            &lc.refine,
            self.cfg.min_probability as f32,
        );
        Some((n, s, entry.submap.local_pose.inverse().compose(&refined)))
    }
}
