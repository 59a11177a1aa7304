//! Coverage of exploration policies on a set of plans (`ganslam eval-agent`).
use houseexpo::Plan;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::{SimConfig, World};

use crate::episode::{AgentSpec, run_episode};
use crate::{AgentError, FrontierParams, PolicyKind};

/// A plan that could not be simulated: (plan id, reason).
pub type PlanFailure = (String, String);

/// One policy's coverage over the plans.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PolicyScore {
    pub policy: String,
    pub episodes: usize,
    pub mean: f64,
    pub std: f64,
    /// Coverage per episode, in plan order.
    pub coverage: Vec<f64>,
    /// Episodes that hit a wall at least once.
    pub crashed: usize,
}

/// Run every policy on every plan for `steps` steps (same start pose and error draws for all
/// policies on a plan: the episode seed depends on the plan index only). `done` is called
/// once per finished plan.
pub fn eval_policies(
    plans: &[Plan],
    sim_cfg: &SimConfig,
    policies: &[String],
    steps: usize,
    severity: f64,
    seed: u64,
    done: &(dyn Fn() + Sync),
) -> Result<(Vec<PolicyScore>, Vec<PlanFailure>), AgentError> {
    for p in policies {
        PolicyKind::parse(p)?;
    }
    let frontier = FrontierParams::default();
    let per_plan: Vec<Result<Vec<(f64, bool)>, PlanFailure>> = plans
        .par_iter()
        .enumerate()
        .map(|(k, plan)| {
            let s = crate::seed::sub_seed(seed, k as u64);
            let world =
                World::from_plan(plan, sim_cfg, s).map_err(|e| (plan.id.clone(), e.to_string()))?;
            let out = policies
                .iter()
                .map(|p| {
                    let spec = AgentSpec {
                        policy: p.clone(),
                        steps,
                        severity,
                    };
                    run_episode(&world, sim_cfg, &spec, &frontier, s)
                        .map(|e| (e.coverage, e.crashed))
                        .map_err(|e| (plan.id.clone(), e.to_string()))
                })
                .collect();
            done();
            out
        })
        .collect();
    let mut failures = Vec::new();
    let mut cov: Vec<Vec<(f64, bool)>> = vec![Vec::new(); policies.len()];
    for r in per_plan {
        match r {
            Ok(v) => {
                for (i, c) in v.into_iter().enumerate() {
                    cov[i].push(c);
                }
            }
            Err(f) => failures.push(f),
        }
    }
    // A policy that cannot load (bad path) fails on every plan: report it as an error.
    if let Some((_, msg)) = failures.first()
        && failures.len() == plans.len()
    {
        return Err(AgentError::Config {
            key: "policies".into(),
            msg: msg.clone(),
        });
    }
    let scores = policies
        .iter()
        .zip(cov)
        .map(|(p, c)| {
            let n = c.len();
            let mean = c.iter().map(|x| x.0).sum::<f64>() / n.max(1) as f64;
            let var = c.iter().map(|x| (x.0 - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
            PolicyScore {
                policy: p.clone(),
                episodes: n,
                mean,
                std: var.sqrt(),
                crashed: c.iter().filter(|x| x.1).count(),
                coverage: c.into_iter().map(|x| x.0).collect(),
            }
        })
        .collect();
    Ok((scores, failures))
}
