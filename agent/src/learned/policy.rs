//! A trained policy behind the [`Policy`] trait, so `learned:PATH` works wherever `random` and
//! `frontier` do (`generate`, `eval-agent`).
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::env::action_of;
use super::net::{N_ACTIONS, PolicyNet};
use super::obs::observe;
use super::ppo::{PolicyMeta, load_module, sample_action};
use crate::policy::{Observation, Policy};
use crate::{Action, AgentError};

pub struct LearnedPolicy {
    name: String,
    meta: PolicyMeta,
    net: PolicyNet,
    dev: Device,
    rng: ChaCha8Rng,
    buf: Vec<f32>,
}

/// `PATH` may be the weights file (`policy.bpk`, with `policy.json` beside it) or the folder
/// holding both.
pub fn resolve(path: &Path) -> (PathBuf, PathBuf) {
    let bpk = if path.is_dir() {
        path.join("policy.bpk")
    } else {
        path.to_path_buf()
    };
    let json = bpk.with_extension("json");
    (bpk, json)
}

/// Read `policy.json` of a trained policy.
pub fn load_meta(path: &Path) -> Result<PolicyMeta, AgentError> {
    let (_, json) = resolve(path);
    let text = std::fs::read_to_string(&json).map_err(|e| AgentError::File {
        path: json.clone(),
        msg: format!("cannot read the policy's description (policy.json): {e}"),
    })?;
    let meta: PolicyMeta = serde_json::from_str(&text).map_err(|e| AgentError::File {
        path: json.clone(),
        msg: format!("line {} column {}: {e}", e.line(), e.column()),
    })?;
    meta.obs.validate().map_err(|msg| AgentError::File {
        path: json.clone(),
        msg,
    })?;
    Ok(meta)
}

impl LearnedPolicy {
    /// Load a trained policy; actions are sampled from its distribution with `seed`.
    pub fn load(path: &Path, seed: u64) -> Result<Self, AgentError> {
        let meta = load_meta(path)?;
        let (bpk, _) = resolve(path);
        let dev = Device::flex();
        let net = load_module(PolicyNet::new(&meta.net, meta.obs.size, &dev), &bpk)?;
        Ok(LearnedPolicy {
            name: format!("learned:{}", path.display()),
            buf: vec![0.0; meta.obs.len()],
            meta,
            net,
            dev,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    pub fn meta(&self) -> &PolicyMeta {
        &self.meta
    }

    /// Action probabilities (forward, left, right) for an observation.
    pub fn probabilities(&mut self, obs: &Observation) -> Vec<f32> {
        observe(obs.map, &obs.pose, &self.meta.obs, &mut self.buf);
        let (p, _) = self
            .net
            .infer(self.buf.clone(), 1, self.meta.obs.size, &self.dev);
        p
    }
}

impl Policy for LearnedPolicy {
    fn act(&mut self, obs: &Observation) -> Action {
        let p = self.probabilities(obs);
        let u = self.rng.random::<f32>();
        action_of(sample_action(&p[..N_ACTIONS.min(p.len())], u))
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}
