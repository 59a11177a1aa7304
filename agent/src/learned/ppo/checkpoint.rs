//! Sealed policy weights, the trainer's checkpoint and the exact resume from it.
use super::*;

pub(super) fn weights_err(path: &Path, e: impl std::fmt::Debug) -> AgentError {
    AgentError::File {
        path: path.to_path_buf(),
        msg: format!("cannot read/write weights: {e:?}"),
    }
}

/// Atomic write (parent folders created by `write_atomic`).
pub(super) fn write(path: &Path, bytes: &[u8]) -> Result<(), AgentError> {
    ogm::io::write_atomic(path, bytes).map_err(|e| AgentError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

pub(super) fn read(path: &Path) -> Result<Vec<u8>, AgentError> {
    std::fs::read(path).map_err(|e| AgentError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// The fingerprint a weight file is sealed with (`ogm::io::seal`): the module's type without
/// its backend, and its parameter count.
pub fn module_tag<M: Module>(m: &M) -> String {
    let ty = std::any::type_name::<M>();
    let ty = ty.split('<').next().unwrap_or(ty);
    let ty = ty.rsplit("::").next().unwrap_or(ty);
    format!("{ty}/{}", m.num_params())
}

pub(super) fn optimizer_tag<M: Module>(m: &M) -> String {
    format!("optimizer of {}", module_tag(m))
}

/// A sealed file's payload, checked against `tag`.
pub(super) fn read_sealed(path: &Path, tag: &str) -> Result<Vec<u8>, AgentError> {
    let bytes = read(path)?;
    Ok(ogm::io::unseal(&bytes, tag, path)?.to_vec())
}

/// Save a module as burnpack with its checksum trailer, atomically.
pub fn save_module<M: Module>(m: &M, path: &Path) -> Result<(), AgentError> {
    let bytes = m
        .clone()
        .into_record()
        .into_bytes()
        .map_err(|e| weights_err(path, e))?;
    write(path, &ogm::io::seal(&bytes, &module_tag(m)))
}

/// Load burnpack weights into `m` (same architecture), checksum and fingerprint checked first.
pub fn load_module<M: Module>(m: M, path: &Path) -> Result<M, AgentError> {
    let bytes = read_sealed(path, &module_tag(&m))?;
    let rec =
        ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes)).map_err(|e| weights_err(path, e))?;
    m.try_load_record(rec).map_err(|e| weights_err(path, e))
}

pub(super) fn to_json<T: Serialize>(v: &T) -> Vec<u8> {
    serde_json::to_vec_pretty(v).unwrap_or_default()
}

impl PpoTrainer {
    /// Write `dir/checkpoint/` (built in `checkpoint.tmp/`, then swapped in) and the inference
    /// policy `dir/policy.bpk` + `dir/policy.json`.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), AgentError> {
        let io = |p: &Path, e| AgentError::Io {
            path: p.to_path_buf(),
            source: e,
        };
        let tmp = dir.join("checkpoint.tmp");
        let fin = dir.join("checkpoint");
        let old = dir.join("checkpoint.old");
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| io(&tmp, e))?;
        }
        save_module(&self.net, &tmp.join("policy.bpk"))?;
        let p = tmp.join("optim.bpk");
        let bytes = self.opt.into_bytes().map_err(|e| weights_err(&p, e))?;
        let bytes = ogm::io::seal(&bytes, &optimizer_tag(&self.net));
        write(&p, &bytes)?;
        write(&tmp.join("config.json"), &to_json(&self.cfg))?;
        write(&tmp.join("sim.json"), &to_json(&self.sim_cfg))?;
        let st = State {
            updates: self.updates,
            steps: self.steps,
        };
        write(&tmp.join("state.json"), &to_json(&st))?;
        ogm::io::replace_dir(&tmp, &fin, &old).map_err(|(p, e)| io(&p, e))?;
        save_module(&self.net, &dir.join("policy.bpk"))?;
        write(&dir.join("policy.json"), &to_json(&self.meta()))
    }

    /// Continue from `dir/checkpoint/` (or `checkpoint.old/` if a swap was interrupted). The
    /// checkpoint's config and simulator config are used; `total_steps` may be raised.
    pub fn resume(
        dir: &Path,
        total_steps: Option<u64>,
        plans: Vec<Plan>,
        dev: Device,
    ) -> Result<Self, AgentError> {
        let ck = [dir.join("checkpoint"), dir.join("checkpoint.old")]
            .into_iter()
            .find(|d| d.join("state.json").is_file())
            .ok_or_else(|| AgentError::File {
                path: dir.to_path_buf(),
                msg: "no checkpoint/state.json to resume from (a run stopped before its first checkpoint starts again without --resume)".into(),
            })?;
        let parse = |name: &str| -> Result<serde_json::Value, AgentError> {
            let p = ck.join(name);
            serde_json::from_slice(&read(&p)?).map_err(|e| AgentError::File {
                path: p.clone(),
                msg: e.to_string(),
            })
        };
        let bad = |name: &str, e: serde_json::Error| AgentError::File {
            path: ck.join(name),
            msg: e.to_string(),
        };
        let mut cfg: PpoConfig =
            serde_json::from_value(parse("config.json")?).map_err(|e| bad("config.json", e))?;
        if let Some(t) = total_steps {
            cfg.total_steps = t;
        }
        let sim_cfg: SimConfig =
            serde_json::from_value(parse("sim.json")?).map_err(|e| bad("sim.json", e))?;
        let st: State =
            serde_json::from_value(parse("state.json")?).map_err(|e| bad("state.json", e))?;
        let mut t = PpoTrainer::new(cfg, sim_cfg, plans, dev)?;
        t.net = load_module(t.net, &ck.join("policy.bpk"))?;
        let p = ck.join("optim.bpk");
        let bytes = read_sealed(&p, &optimizer_tag(&t.net))?;
        t.opt = Self::adam(&t.cfg)
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| weights_err(&p, e))?;
        t.updates = st.updates;
        t.steps = st.steps;
        Ok(t)
    }
}
