//! HouseExpo's exploration environment (`RobotExplorationT0`) on the project's simulator, and a
//! pool of environments stepped in parallel.
//!
//! Semantics as HouseExpo: actions forward / left / right; the observation is a heading-up crop
//! of the SLAM map around the robot ([`super::obs`]); the reward is the newly observed area;
//! an episode ends when 95 % is explored or at the step limit (a crash does not end it).
//! Differences, on purpose: the area is counted as a fraction of the plan's free area (so
//! large and small houses weigh the same and the episode return is `reward_scale × coverage`),
//! only cells inside the plan count (mapping the outdoors through glass earns nothing), and a
//! forward step into a wall may cost `blocked_penalty`.
use houseexpo::Plan;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::{SimConfig, Simulator, World};

use super::obs::{ObsConfig, observe};
use crate::episode::scaled_errors;
use crate::{Action, AgentError};

/// Episode and reward settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvConfig {
    /// Step limit (HouseExpo's `max_episode_steps`, 200).
    pub max_steps: usize,
    /// Episode ends once this fraction of the plan's free area is observed.
    pub done_coverage: f64,
    /// Reward per unit of coverage gained.
    pub reward_scale: f64,
    /// Subtracted when a forward step is blocked.
    pub blocked_penalty: f64,
    /// Error severity of each episode, drawn uniformly in `[lo, hi]` (see
    /// [`crate::episode::scaled_errors`]), so the policy learns on erroneous maps too.
    pub severity: [f64; 2],
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            max_steps: 200,
            done_coverage: 0.95,
            reward_scale: 10.0,
            blocked_penalty: 0.05,
            severity: [0.0, 1.0],
        }
    }
}

impl EnvConfig {
    pub fn validate(&self) -> Result<(), String> {
        if self.max_steps == 0 {
            return Err("env.max_steps must be > 0".into());
        }
        if !(self.done_coverage > 0.0 && self.done_coverage <= 1.0) {
            return Err(format!(
                "env.done_coverage must be in (0, 1], got {}",
                self.done_coverage
            ));
        }
        let [lo, hi] = self.severity;
        if !(lo >= 0.0 && hi >= lo && hi.is_finite()) {
            return Err(format!(
                "env.severity must be [lo, hi] with 0 <= lo <= hi, got [{lo}, {hi}]"
            ));
        }
        if !(self.reward_scale.is_finite() && self.blocked_penalty.is_finite()) {
            return Err("env.reward_scale and env.blocked_penalty must be finite".into());
        }
        Ok(())
    }
}

/// What one step returns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Transition {
    pub reward: f32,
    /// 95 % explored: a true end (no bootstrapping).
    pub done: bool,
    /// Step limit reached: the episode is cut, the value of the last state still counts.
    pub truncated: bool,
    /// Coverage when the episode ended (meaningful when `done || truncated`).
    pub coverage: f64,
    /// Return of the episode that ended.
    pub episode_return: f64,
}

/// One environment: a simulator on a plan drawn from the training plans at every reset.
pub struct ExploreEnv {
    sim_cfg: SimConfig,
    env: EnvConfig,
    obs: ObsConfig,
    rng: ChaCha8Rng,
    sim: Option<Simulator>,
    steps: usize,
    ret: f64,
    /// Plans that could not be simulated (id, reason); they are skipped.
    pub failures: Vec<(String, String)>,
}

impl ExploreEnv {
    pub fn new(sim_cfg: SimConfig, env: EnvConfig, obs: ObsConfig, seed: u64) -> Self {
        ExploreEnv {
            sim_cfg,
            env,
            obs,
            rng: ChaCha8Rng::seed_from_u64(seed),
            sim: None,
            steps: 0,
            ret: 0.0,
            failures: Vec::new(),
        }
    }

    /// Start an episode on a random plan of `plans` (plans that fail are skipped; an error
    /// only when 100 draws in a row fail).
    pub fn reset(&mut self, plans: &[Plan]) -> Result<(), AgentError> {
        if plans.is_empty() {
            return Err(AgentError::Config {
                key: "plans".into(),
                msg: "no training plans".into(),
            });
        }
        for _ in 0..100 {
            let plan = &plans[self.rng.random_range(0..plans.len())];
            let [lo, hi] = self.env.severity;
            let sev = if hi > lo {
                self.rng.random_range(lo..=hi)
            } else {
                lo
            };
            let seed: u64 = self.rng.random();
            let cfg = scaled_errors(&self.sim_cfg, sev);
            let made = World::from_plan(plan, &cfg, seed)
                .and_then(|w| Simulator::new(w, &cfg, seed ^ 0x9e37_79b9_7f4a_7c15));
            match made {
                Ok(s) => {
                    self.sim = Some(s);
                    self.steps = 0;
                    self.ret = 0.0;
                    return Ok(());
                }
                Err(e) => {
                    if self.failures.len() < 1000 {
                        self.failures.push((plan.id.clone(), e.to_string()));
                    }
                }
            }
        }
        Err(AgentError::Sim {
            plan: "<training plans>".into(),
            msg: "100 plans in a row could not be simulated; last: ".to_string()
                + self.failures.last().map(|f| f.1.as_str()).unwrap_or(""),
        })
    }

    /// The current observation into `out` ([`ObsConfig::len`] values).
    pub fn observe(&self, out: &mut [f32]) {
        if let Some(s) = &self.sim {
            observe(s.observed_grid(), &s.estimated_pose(), &self.obs, out);
        }
    }

    pub fn coverage(&self) -> f64 {
        self.sim.as_ref().map_or(0.0, |s| s.coverage())
    }

    pub fn simulator(&self) -> Option<&Simulator> {
        self.sim.as_ref()
    }

    /// Apply `action`; the caller resets after `done || truncated`.
    pub fn step(&mut self, action: Action) -> Transition {
        let Some(sim) = self.sim.as_mut() else {
            return Transition::default();
        };
        let before = sim.coverage();
        let r = sim.step(action);
        let after = sim.coverage();
        let mut reward = self.env.reward_scale * (after - before);
        if r.blocked && action == Action::Forward {
            reward -= self.env.blocked_penalty;
        }
        self.steps += 1;
        self.ret += reward;
        let done = after >= self.env.done_coverage;
        let truncated = !done && self.steps >= self.env.max_steps;
        Transition {
            reward: reward as f32,
            done,
            truncated,
            coverage: after,
            episode_return: self.ret,
        }
    }
}

/// Action index as the network orders it (HouseExpo's `Discrete(3)`).
pub fn action_of(i: usize) -> Action {
    match i {
        0 => Action::Forward,
        1 => Action::Left,
        _ => Action::Right,
    }
}

/// `n` environments stepped together (rayon), each with its own seed.
pub struct EnvPool {
    pub envs: Vec<ExploreEnv>,
    obs_len: usize,
}

impl EnvPool {
    pub fn new(
        sim_cfg: &SimConfig,
        env: EnvConfig,
        obs: ObsConfig,
        n: usize,
        seed: u64,
        plans: &[Plan],
    ) -> Result<Self, AgentError> {
        let mut envs: Vec<ExploreEnv> = (0..n)
            .map(|k| {
                ExploreEnv::new(
                    sim_cfg.clone(),
                    env,
                    obs,
                    crate::seed::sub_seed(seed, 100 + k as u64),
                )
            })
            .collect();
        envs.par_iter_mut()
            .map(|e| e.reset(plans))
            .collect::<Result<Vec<()>, _>>()?;
        Ok(EnvPool {
            envs,
            obs_len: obs.len(),
        })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Start every env on a fresh episode drawn from `seed` (env k from `sub_seed(seed, k)`).
    pub fn reseed(&mut self, seed: u64, plans: &[Plan]) -> Result<(), AgentError> {
        self.envs
            .par_iter_mut()
            .enumerate()
            .map(|(k, e)| {
                e.rng = ChaCha8Rng::seed_from_u64(crate::seed::sub_seed(seed, k as u64));
                e.reset(plans)
            })
            .collect::<Result<Vec<()>, _>>()
            .map(|_| ())
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// All current observations, env after env.
    pub fn observe(&self, out: &mut Vec<f32>) {
        out.resize(self.envs.len() * self.obs_len, 0.0);
        out.par_chunks_mut(self.obs_len)
            .zip(self.envs.par_iter())
            .for_each(|(o, e)| e.observe(o));
    }

    /// Step every env with its action. Envs whose episode ended are reset when `reset` (pass
    /// false on a rollout's last step when the next rollout reseeds anyway); the observation of
    /// the state the episode ended in is written to `last_obs` first (for bootstrapping a
    /// truncated episode's value).
    pub fn step(
        &mut self,
        actions: &[usize],
        plans: &[Plan],
        last_obs: &mut Vec<f32>,
        reset: bool,
    ) -> Result<Vec<Transition>, AgentError> {
        let len = self.obs_len;
        last_obs.resize(self.envs.len() * len, 0.0);
        self.envs
            .par_iter_mut()
            .zip(actions.par_iter())
            .zip(last_obs.par_chunks_mut(len))
            .map(|((e, &a), o)| {
                let t = e.step(action_of(a));
                if t.done || t.truncated {
                    e.observe(o);
                    if reset {
                        e.reset(plans)?;
                    }
                }
                Ok(t)
            })
            .collect()
    }
}
