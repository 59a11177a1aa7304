//! PPO (clipped surrogate, GAE, value loss, entropy bonus, epochs of minibatches) for the
//! exploration policy, on Burn's CPU backend.
//!
//! Every update starts all environments on fresh episodes drawn from `(seed, update)`, and the
//! action samples and minibatch order are drawn from the same pair, so a run resumed from a
//! checkpoint (weights, Adam state, counters) continues exactly as the uninterrupted one.
//! Rollouts run on a `valid()` copy of the network (no autodiff graph; see burn#4339).
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
pub use burn::tensor::Device;
use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::{Bytes, Int, Tensor, TensorData};
use houseexpo::Plan;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::SimConfig;

use super::env::{EnvConfig, EnvPool, Transition};
use super::net::{N_ACTIONS, NetConfig, PolicyNet};
use super::obs::{CHANNELS, ObsConfig};
use crate::AgentError;
use crate::seed::sub_seed;

mod checkpoint;
pub use checkpoint::{load_module, module_tag, save_module};

/// The training device: Burn's Flex CPU backend with autodiff.
pub fn train_device() -> Device {
    Device::flex().autodiff()
}

/// `configs/agent/ppo.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
    /// Simulator config file (a relative path is relative to this config file's folder).
    pub sim: String,
    pub seed: u64,
    /// Environments stepped in parallel.
    pub n_envs: usize,
    /// Steps per environment per update.
    pub rollout: usize,
    /// Environment steps of the whole run.
    pub total_steps: u64,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Samples per gradient step.
    pub minibatch: usize,
    pub lr: f64,
    /// Linear decay of the learning rate to 0 over the run.
    pub lr_decay: bool,
    pub gamma: f64,
    pub gae_lambda: f64,
    /// PPO clip range ε.
    pub clip: f64,
    pub vf_coef: f64,
    pub ent_coef: f64,
    /// Gradient norm clip (per parameter tensor, Burn's `GradientClipping::Norm`); 0 = off.
    pub max_grad_norm: f64,
    /// Checkpoint every this many updates.
    pub checkpoint_every: u64,
    pub env: EnvConfig,
    pub obs: ObsConfig,
    pub net: NetConfig,
}

impl PpoConfig {
    pub fn load(path: &Path) -> Result<Self, AgentError> {
        let text = std::fs::read_to_string(path).map_err(|e| AgentError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        let c: PpoConfig = serde_json::from_str(&text).map_err(|e| AgentError::File {
            path: path.to_path_buf(),
            msg: format!("line {} column {}: {e}", e.line(), e.column()),
        })?;
        c.validate().map_err(|msg| AgentError::File {
            path: path.to_path_buf(),
            msg,
        })?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<(), String> {
        let pos = |k: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{k} must be > 0, got {v}"))
            }
        };
        for (k, v) in [
            ("n_envs", self.n_envs),
            ("rollout", self.rollout),
            ("epochs", self.epochs),
            ("minibatch", self.minibatch),
        ] {
            if v == 0 {
                return Err(format!("{k} must be > 0"));
            }
        }
        if self.checkpoint_every == 0 {
            return Err("checkpoint_every must be > 0".into());
        }
        pos("lr", self.lr)?;
        pos("clip", self.clip)?;
        for (k, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("{k} must be in [0, 1], got {v}"));
            }
        }
        for (k, v) in [
            ("vf_coef", self.vf_coef),
            ("ent_coef", self.ent_coef),
            ("max_grad_norm", self.max_grad_norm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{k} must be >= 0, got {v}"));
            }
        }
        self.env.validate()?;
        self.obs.validate()?;
        if self.net.conv.contains(&0) || self.net.hidden == 0 {
            return Err("net widths must be > 0".into());
        }
        Ok(())
    }

    /// The simulator config file this config names: a relative path is relative to the
    /// config file's folder (as in the generator's configs).
    pub fn sim_path(&self, config_path: &Path) -> PathBuf {
        let p = PathBuf::from(&self.sim);
        if p.is_absolute() {
            return p;
        }
        config_path.parent().map(|d| d.join(&p)).unwrap_or(p)
    }

    pub fn samples_per_update(&self) -> u64 {
        (self.n_envs * self.rollout) as u64
    }

    pub fn total_updates(&self) -> u64 {
        self.total_steps.div_ceil(self.samples_per_update()).max(1)
    }
}

/// Generalised advantage estimation over a rollout stored time-major (`[t * n + env]`).
///
/// `next_values[i]` is the value the transition bootstraps from: V(s_{t+1}) while the episode
/// goes on, V(last state) of a truncated episode, 0 after a true end. `cut[i]` marks the last
/// step of an episode (done or truncated), where the advantage chain stops.
/// Returns (advantages, returns = advantages + values).
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    next_values: &[f32],
    cut: &[bool],
    n_envs: usize,
    gamma: f64,
    lambda: f64,
) -> (Vec<f32>, Vec<f32>) {
    let len = rewards.len();
    let mut adv = vec![0.0f32; len];
    let steps = len / n_envs.max(1);
    for e in 0..n_envs {
        let mut acc = 0.0f64;
        for t in (0..steps).rev() {
            let i = t * n_envs + e;
            if cut[i] {
                acc = 0.0;
            }
            let delta = rewards[i] as f64 + gamma * next_values[i] as f64 - values[i] as f64;
            acc = delta + gamma * lambda * acc;
            adv[i] = acc as f32;
        }
    }
    let ret = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, ret)
}

/// The pieces of the PPO loss of one minibatch (scalars for the log).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LossParts {
    pub policy: f32,
    pub value: f32,
    pub entropy: f32,
    /// Fraction of samples whose ratio left [1 − ε, 1 + ε].
    pub clip_frac: f32,
    /// Mean of (old log-prob − new log-prob), an estimate of KL(old ‖ new).
    pub approx_kl: f32,
}

/// A minibatch as tensors.
pub struct Batch {
    pub obs: Tensor<4>,
    pub actions: Tensor<1, Int>,
    pub old_logp: Tensor<1>,
    pub adv: Tensor<1>,
    pub returns: Tensor<1>,
}

/// PPO loss `L = −mean(min(r·A, clip(r, 1−ε, 1+ε)·A)) + c_v·mean((V − R)²) − c_e·H`, from the
/// network outputs of a minibatch. Returns the total (for `backward`) and its parts.
pub fn ppo_loss(
    logits: Tensor<2>,
    values: Tensor<1>,
    b: &Batch,
    clip: f64,
    vf_coef: f64,
    ent_coef: f64,
) -> (Tensor<1>, LossParts) {
    let [n, _] = logits.dims();
    let logp_all = log_softmax(logits.clone(), 1);
    let logp = logp_all
        .clone()
        .gather(1, b.actions.clone().reshape([n, 1]))
        .reshape([n]);
    let log_ratio = logp.clone() - b.old_logp.clone();
    let ratio = log_ratio.clone().exp();
    let s1 = ratio.clone() * b.adv.clone();
    let s2 = ratio.clone().clamp(1.0 - clip, 1.0 + clip) * b.adv.clone();
    let policy = -s1.min_pair(s2).mean();
    let value = (values - b.returns.clone()).powi_scalar(2).mean();
    let entropy = -(softmax(logits, 1) * logp_all).sum_dim(1).mean();
    let total =
        policy.clone() + value.clone().mul_scalar(vf_coef) - entropy.clone().mul_scalar(ent_coef);
    let scalar = |t: Tensor<1>| {
        t.into_data()
            .try_into_vec_as::<f32>()
            .ok()
            .and_then(|v| v.first().copied())
            .unwrap_or(f32::NAN)
    };
    let clipped = (ratio.clone() - 1.0)
        .abs()
        .greater_elem(clip)
        .float()
        .mean();
    let parts = LossParts {
        policy: scalar(policy),
        value: scalar(value),
        entropy: scalar(entropy),
        clip_frac: scalar(clipped),
        approx_kl: scalar(-log_ratio.mean()),
    };
    (total, parts)
}

/// Sample an action index from probabilities with a uniform draw `u` ∈ [0, 1).
pub fn sample_action(p: &[f32], u: f32) -> usize {
    let mut acc = 0.0;
    for (i, &q) in p.iter().enumerate() {
        acc += q;
        if u < acc {
            return i;
        }
    }
    p.len().saturating_sub(1)
}

/// What a trained policy needs at inference, stored as `policy.json` beside `policy.bpk`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyMeta {
    pub obs: ObsConfig,
    pub net: NetConfig,
    /// The simulator config the policy was trained in (`eval-agent`'s default).
    pub sim: SimConfig,
    pub env: EnvConfig,
    /// Environment steps of training.
    pub trained_steps: u64,
}

/// One line of `train.jsonl` per update.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateLog {
    pub update: u64,
    pub steps: u64,
    pub lr: f64,
    /// Environment steps per second of this update (rollout and learning together).
    pub steps_per_s: f64,
    pub rollout_s: f64,
    pub learn_s: f64,
    /// Episodes that ended during the rollout, and their mean return and final coverage
    /// (the step-limit coverage when `rollout` equals the episode length).
    pub episodes: usize,
    pub mean_return: f64,
    pub mean_coverage: f64,
    pub loss: LossParts,
}

#[derive(Serialize, Deserialize)]
struct State {
    updates: u64,
    steps: u64,
}

/// PPO training state: network, optimizer, environments and counters.
pub struct PpoTrainer {
    pub cfg: PpoConfig,
    pub sim_cfg: SimConfig,
    dev: Device,
    pub net: PolicyNet,
    opt: ModuleOptimizer,
    pool: EnvPool,
    plans: Vec<Plan>,
    pub updates: u64,
    pub steps: u64,
}

impl PpoTrainer {
    /// A fresh policy (seeded from `cfg.seed`); `dev` must be an autodiff device. The seed goes
    /// to Burn's device generator, which is shared by the process: build trainers one at a time.
    pub fn new(
        cfg: PpoConfig,
        sim_cfg: SimConfig,
        plans: Vec<Plan>,
        dev: Device,
    ) -> Result<Self, AgentError> {
        cfg.validate().map_err(|msg| AgentError::Config {
            key: "ppo".into(),
            msg,
        })?;
        dev.seed(cfg.seed);
        let net = PolicyNet::new(&cfg.net, cfg.obs.size, &dev);
        let pool = EnvPool::new(&sim_cfg, cfg.env, cfg.obs, cfg.n_envs, cfg.seed, &plans)?;
        let opt = Self::adam(&cfg);
        Ok(PpoTrainer {
            cfg,
            sim_cfg,
            dev,
            net,
            opt,
            pool,
            plans,
            updates: 0,
            steps: 0,
        })
    }

    fn adam(cfg: &PpoConfig) -> ModuleOptimizer {
        let mut a = AdamConfig::new().with_epsilon(1e-5);
        if cfg.max_grad_norm > 0.0 {
            a = a.with_grad_clipping(Some(burn::grad_clipping::GradientClippingConfig::Norm(
                cfg.max_grad_norm as f32,
            )));
        }
        a.init()
    }

    pub fn done(&self) -> bool {
        self.updates >= self.cfg.total_updates()
    }

    fn lr(&self) -> f64 {
        if self.cfg.lr_decay {
            let f = 1.0 - self.updates as f64 / self.cfg.total_updates() as f64;
            self.cfg.lr * f.max(0.0)
        } else {
            self.cfg.lr
        }
    }

    /// Plans that the environments skipped (id, reason).
    pub fn failures(&self) -> Vec<(String, String)> {
        self.pool
            .envs
            .iter()
            .flat_map(|e| e.failures.iter().cloned())
            .collect()
    }

    /// One update: a rollout of `n_envs × rollout` steps, then PPO epochs over it.
    pub fn update(&mut self) -> Result<UpdateLog, AgentError> {
        let t0 = Instant::now();
        let c = self.cfg.clone();
        let (n, t_len, l) = (c.n_envs, c.rollout, c.obs.len());
        let seed = sub_seed(c.seed, 1_000_000 + self.updates);
        self.pool.reseed(seed, &self.plans)?;
        let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, 7));
        let inner = self.dev.clone().inner();
        let policy = self.net.valid();
        let size = c.obs.size;

        let total = n * t_len;
        let mut obs = Vec::with_capacity(total * l);
        let mut actions = vec![0usize; total];
        let mut logp = vec![0.0f32; total];
        let mut values = vec![0.0f32; total];
        let mut rewards = vec![0.0f32; total];
        let mut next_values = vec![0.0f32; total];
        let mut cut = vec![false; total];
        let mut cur = Vec::new();
        let mut last = Vec::new();
        let (mut episodes, mut sum_ret, mut sum_cov) = (0usize, 0.0f64, 0.0f64);
        for t in 0..t_len {
            self.pool.observe(&mut cur);
            let (p, v) = policy.infer(cur.clone(), n, size, &inner);
            obs.extend_from_slice(&cur);
            let mut acts = vec![0usize; n];
            for e in 0..n {
                let i = t * n + e;
                let pe = &p[e * N_ACTIONS..(e + 1) * N_ACTIONS];
                let a = sample_action(pe, rng.random::<f32>());
                acts[e] = a;
                actions[i] = a;
                logp[i] = pe[a].max(1e-12).ln();
                values[i] = v[e];
                if t > 0 && !cut[i - n] {
                    next_values[i - n] = v[e];
                }
            }
            // The next update reseeds every env, so episodes ending on the last step stay ended.
            let trans: Vec<Transition> =
                self.pool
                    .step(&acts, &self.plans, &mut last, t + 1 < t_len)?;
            let mut trunc = Vec::new();
            for (e, tr) in trans.iter().enumerate() {
                let i = t * n + e;
                rewards[i] = tr.reward;
                if tr.done || tr.truncated {
                    cut[i] = true;
                    episodes += 1;
                    sum_ret += tr.episode_return;
                    sum_cov += tr.coverage;
                    if tr.truncated {
                        trunc.push(e);
                    }
                }
            }
            if !trunc.is_empty() {
                let rows: Vec<f32> = trunc
                    .iter()
                    .flat_map(|&e| last[e * l..(e + 1) * l].iter().copied())
                    .collect();
                let (_, vb) = policy.infer(rows, trunc.len(), size, &inner);
                for (k, &e) in trunc.iter().enumerate() {
                    next_values[t * n + e] = vb[k];
                }
            }
        }
        // Bootstrap the last step of episodes still running.
        self.pool.observe(&mut cur);
        let (_, v_end) = policy.infer(cur.clone(), n, size, &inner);
        for (e, &v) in v_end.iter().enumerate().take(n) {
            let i = (t_len - 1) * n + e;
            if !cut[i] {
                next_values[i] = v;
                cut[i] = true;
            }
        }
        let (adv, ret) = gae(
            &rewards,
            &values,
            &next_values,
            &cut,
            n,
            c.gamma,
            c.gae_lambda,
        );
        let rollout_s = t0.elapsed().as_secs_f64();

        let t1 = Instant::now();
        let lr = self.lr();
        let mut idx: Vec<usize> = (0..total).collect();
        let mut sums = LossParts::default();
        let mut n_mb = 0usize;
        for _ in 0..c.epochs {
            idx.shuffle(&mut rng);
            for mb in idx.chunks(c.minibatch) {
                let m = mb.len();
                let mut o = Vec::with_capacity(m * l);
                for &i in mb {
                    o.extend_from_slice(&obs[i * l..(i + 1) * l]);
                }
                let a_mb: Vec<f32> = mb.iter().map(|&i| adv[i]).collect();
                let mean = a_mb.iter().sum::<f32>() / m as f32;
                let sd = (a_mb.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / m as f32).sqrt();
                let a_n: Vec<f32> = a_mb.iter().map(|a| (a - mean) / (sd + 1e-8)).collect();
                let dev = &self.dev;
                let batch = Batch {
                    obs: Tensor::from_data(TensorData::new(o, [m, CHANNELS, size, size]), dev),
                    actions: Tensor::from_data(
                        TensorData::new(mb.iter().map(|&i| actions[i] as i64).collect(), [m]),
                        dev,
                    ),
                    old_logp: Tensor::from_data(
                        TensorData::new(mb.iter().map(|&i| logp[i]).collect(), [m]),
                        dev,
                    ),
                    adv: Tensor::from_data(TensorData::new(a_n, [m]), dev),
                    returns: Tensor::from_data(
                        TensorData::new(mb.iter().map(|&i| ret[i]).collect(), [m]),
                        dev,
                    ),
                };
                let (logits, v) = self.net.forward(batch.obs.clone());
                let (loss, parts) = ppo_loss(logits, v, &batch, c.clip, c.vf_coef, c.ent_coef);
                let grads = GradientsParams::from_grads(loss.backward(), &self.net);
                self.net = self.opt.step(lr, self.net.clone(), grads);
                sums.policy += parts.policy;
                sums.value += parts.value;
                sums.entropy += parts.entropy;
                sums.clip_frac += parts.clip_frac;
                sums.approx_kl += parts.approx_kl;
                n_mb += 1;
            }
        }
        let k = n_mb.max(1) as f32;
        self.updates += 1;
        self.steps += total as u64;
        let learn_s = t1.elapsed().as_secs_f64();
        Ok(UpdateLog {
            update: self.updates,
            steps: self.steps,
            lr,
            steps_per_s: total as f64 / (rollout_s + learn_s).max(1e-9),
            rollout_s,
            learn_s,
            episodes,
            mean_return: if episodes > 0 {
                sum_ret / episodes as f64
            } else {
                0.0
            },
            mean_coverage: if episodes > 0 {
                sum_cov / episodes as f64
            } else {
                0.0
            },
            loss: LossParts {
                policy: sums.policy / k,
                value: sums.value / k,
                entropy: sums.entropy / k,
                clip_frac: sums.clip_frac / k,
                approx_kl: sums.approx_kl / k,
            },
        })
    }

    pub fn meta(&self) -> PolicyMeta {
        PolicyMeta {
            obs: self.cfg.obs,
            net: self.cfg.net,
            sim: self.sim_cfg.clone(),
            env: self.cfg.env,
            trained_steps: self.steps,
        }
    }
}

#[cfg(test)]
mod tests;
