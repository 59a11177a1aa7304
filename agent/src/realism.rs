//! How much a simulated map looks like a real SLAM map of the same building, measured as the
//! GAN-SLAM paper does: the SSIM between the simulator's erroneous map of a drawn floor plan
//! and a real map of that building, after registering the plan onto the real map.
//!
//! The plan is registered once ([`ogm::align`]); that similarity also gives the plan's metric
//! size (the real map's resolution times the registration's scale). Each run explores the
//! plan's raster world ([`sim::World::from_raster`]) with a frontier agent under a simulator
//! preset, and its erroneous map is drawn on the plan's pixels and then on the real map's grid
//! through the same similarity, where [`ogm::metrics::ssim::ssim`] compares the two.
use ogm::align::{Similarity, warp_cells, warp_plan};
use ogm::metrics::ssim::ssim_known;
use ogm::{Cell, GridMeta, Pose2, TrinaryGrid};
use serde::Serialize;
use sim::{SimConfig, World};

use crate::{AgentError, AgentSpec, FrontierParams, run_episode};

/// One simulated survey of a plan, scored against the real map.
#[derive(Clone, Debug, Serialize)]
pub struct RealismRun {
    pub seed: u64,
    pub ssim: f64,
    /// Observed fraction of the plan's floor.
    pub coverage: f64,
    pub steps: usize,
}

/// A plan and the real map it was registered onto.
pub struct RegisteredPlan<'a> {
    pub id: &'a str,
    /// The plan's pixels, in any frame (only the cell grid is used).
    pub plan: &'a TrinaryGrid,
    pub map: &'a TrinaryGrid,
    /// Map cells from plan cells ([`ogm::align::Alignment::map_from_plan`]).
    pub map_from_plan: &'a Similarity,
}

impl RegisteredPlan<'_> {
    /// The plan with its metric cell size: the map's resolution times the registration's
    /// scale (map cells per plan cell), origin at its lower-left corner.
    pub fn metric_plan(&self) -> TrinaryGrid {
        let res = self.map.resolution() * self.map_from_plan.scale;
        let m = self.plan.meta();
        let meta = GridMeta::new(m.width, m.height, res, Pose2::default());
        TrinaryGrid::from_vec(meta, self.plan.data().to_vec())
            .unwrap_or_else(|| TrinaryGrid::new(meta, Cell::Unknown))
    }

    /// A map made in the metric plan's frame, drawn on the real map's grid as it is (by
    /// [`warp_cells`], not thickened by [`warp_plan`]'s wall pass).
    pub fn on_map(&self, observed: &TrinaryGrid) -> TrinaryGrid {
        let plan = self.metric_plan();
        let pm = *plan.meta();
        let mut on_plan = TrinaryGrid::new(pm, Cell::Unknown);
        for iy in 0..pm.height {
            for ix in 0..pm.width {
                let (x, y) = pm.cell_center(ix, iy);
                let (gx, gy) = observed.meta().world_to_grid(x, y);
                if let Some(&c) = observed.get_i(gx.floor() as i64, gy.floor() as i64) {
                    on_plan.set(ix, iy, c);
                }
            }
        }
        warp_cells(&on_plan, self.map.meta(), self.map_from_plan)
    }

    /// `runs` surveys (seeds `seed..seed+runs`) under `cfg` with `spec`'s agent, each scored.
    pub fn survey(
        &self,
        cfg: &SimConfig,
        spec: &AgentSpec,
        frontier: &FrontierParams,
        seed: u64,
        runs: usize,
    ) -> Result<Vec<(RealismRun, TrinaryGrid)>, AgentError> {
        let plan = self.metric_plan();
        (0..runs as u64)
            .map(|k| {
                let s = seed + k;
                let world = World::from_raster(self.id, &plan, cfg, s).map_err(|e| {
                    AgentError::Sim {
                        plan: self.id.to_string(),
                        msg: e.to_string(),
                    }
                })?;
                let ep = run_episode(&world, cfg, spec, frontier, s)?;
                let drawn = self.on_map(&ep.observed);
                let score = ssim_known(self.map, &drawn).ok_or_else(|| AgentError::Sim {
                    plan: self.id.to_string(),
                    msg: "the real map is too small for SSIM (under 11 cells a side) or knows no cell".into(),
                })?;
                let run = RealismRun {
                    seed: s,
                    ssim: score,
                    coverage: ep.coverage,
                    steps: ep.steps,
                };
                Ok((run, drawn))
            })
            .collect()
    }
}

/// The reference SSIM of the registered plan itself against the map (what a perfect,
/// complete simulator map would score).
pub fn plan_ssim(p: &RegisteredPlan) -> Option<f64> {
    ssim_known(p.map, &warp_plan(p.plan, p.map.meta(), p.map_from_plan))
}
