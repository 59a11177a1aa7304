//! Checkpoints and weights: sealed burnpack files tagged with what they hold, the run folder's
//! checkpoint (written aside, then swapped in) and the exact resume from it, the run's logs.
use super::*;

fn to_bytes<M: Module>(m: M, path: &Path) -> Result<Vec<u8>, GanError> {
    let tag = module_tag(&m);
    m.into_record()
        .into_bytes()
        .map(|b| ogm::io::seal(&b, &tag))
        .map_err(|e| GanError::weights(path, format!("{e:?}")))
}

/// The fingerprint a weight file is sealed with: the module's type (without the backend) and
/// its parameter count, so another network's file is refused before it is decoded.
pub fn module_tag<M: Module>(m: &M) -> String {
    let ty = std::any::type_name::<M>();
    let ty = ty.split('<').next().unwrap_or(ty);
    let ty = ty.rsplit("::").next().unwrap_or(ty);
    format!("{ty}/{}", m.num_params())
}

/// The fingerprint of the optimizer state of module `m` (`optim_g.bpk` belongs to the
/// generator it was trained with).
pub fn optimizer_tag<M: Module>(role: &str, m: &M) -> String {
    format!("optimizer {role} of {}", module_tag(m))
}

/// A sealed file's payload, checked against `tag`.
fn read_sealed(path: &Path, tag: &str) -> Result<Vec<u8>, GanError> {
    let bytes = std::fs::read(path).map_err(|e| GanError::io(path, e))?;
    Ok(ogm::io::unseal(&bytes, tag, path)?.to_vec())
}

/// Load weights saved by [`save_module`] into `m` (same architecture); the file's checksum and
/// network fingerprint are checked first.
pub fn load_module<M: Module>(m: M, path: &Path) -> Result<M, GanError> {
    let bytes = read_sealed(path, &module_tag(&m))?;
    let rec = ModuleRecord::from_bytes(Bytes::from_bytes_vec(bytes))
        .map_err(|e| GanError::weights(path, format!("{e:?}")))?;
    m.try_load_record(rec)
        .map_err(|e| GanError::weights(path, format!("{e:?}")))
}

/// Save a module as burnpack, atomically.
pub fn save_module(m: &impl Module, path: &Path) -> Result<(), GanError> {
    let bytes = to_bytes(m.clone(), path)?;
    write_atomic(path, &bytes)
}

/// Save a generator for inference: `path` (burnpack) plus its shapes in `path.json`-style
/// sibling `<stem>.json`.
pub fn save_generator(g: &Generator, model: &ModelConfig, path: &Path) -> Result<(), GanError> {
    save_module(g, path)?;
    let json = serde_json::to_vec_pretty(model).map_err(|e| GanError::Shape(e.to_string()))?;
    write_atomic(&path.with_extension("json"), &json)
}

impl Trainer {
    /// Write a checkpoint into `run/checkpoint/` (built in `checkpoint.tmp/`, then swapped in)
    /// and the inference generator `run/generator.bpk` + `run/generator.json`.
    pub fn save_checkpoint(&self, run: &Path) -> Result<(), GanError> {
        let tmp = run.join("checkpoint.tmp");
        let fin = run.join("checkpoint");
        let old = run.join("checkpoint.old");
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| GanError::io(&tmp, e))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| GanError::io(&tmp, e))?;
        save_module(&self.g, &tmp.join("generator.bpk"))?;
        save_module(&self.d, &tmp.join("discriminator.bpk"))?;
        save_module(&self.f, &tmp.join("patch_f.bpk"))?;
        for (name, o, tag) in [
            ("optim_g.bpk", &self.opt_g, optimizer_tag("g", &self.g)),
            ("optim_d.bpk", &self.opt_d, optimizer_tag("d", &self.d)),
            ("optim_f.bpk", &self.opt_f, optimizer_tag("f", &self.f)),
        ] {
            let p = tmp.join(name);
            let bytes = o
                .into_bytes()
                .map_err(|e| GanError::weights(&p, format!("{e:?}")))?;
            write_atomic(&p, &ogm::io::seal(&bytes, &tag))?;
        }
        let cfg =
            serde_json::to_vec_pretty(&self.cfg).map_err(|e| GanError::Shape(e.to_string()))?;
        write_atomic(&tmp.join("config.json"), &cfg)?;
        let st = serde_json::to_vec(&State { iter: self.iter })
            .map_err(|e| GanError::Shape(e.to_string()))?;
        write_atomic(&tmp.join("state.json"), &st)?;
        ogm::io::replace_dir(&tmp, &fin, &old).map_err(|(p, e)| GanError::io(&p, e))?;
        save_generator(&self.g, &self.cfg.model, &run.join("generator.bpk"))
    }

    /// Continue from `run/checkpoint/` (or `checkpoint.old/` if a swap was interrupted). The
    /// config stored in the checkpoint is used, except `max_iters` etc. from `cfg` when given.
    pub fn resume(
        run: &Path,
        cfg: Option<GanConfig>,
        data: Dataset,
        dev: Device,
    ) -> Result<Self, GanError> {
        let dir = [run.join("checkpoint"), run.join("checkpoint.old")]
            .into_iter()
            .find(|d| d.join("state.json").is_file())
            .ok_or_else(|| {
                GanError::Dataset(format!(
                    "{}: no checkpoint/state.json to resume from (a run stopped before its \
                     first checkpoint starts again without --resume)",
                    run.display()
                ))
            })?;
        let saved = GanConfig::load(&dir.join("config.json"))?;
        let cfg = match cfg {
            Some(c) if c.model != saved.model || c.nce_layers != saved.nce_layers => {
                return Err(GanError::Config {
                    path: dir.join("config.json").display().to_string(),
                    msg: "the given config's network shapes differ from the checkpoint's".into(),
                });
            }
            Some(c) => c,
            None => saved,
        };
        let st_path = dir.join("state.json");
        let st: State = serde_json::from_slice(
            &std::fs::read(&st_path).map_err(|e| GanError::io(&st_path, e))?,
        )
        .map_err(|e| GanError::Config {
            path: st_path.display().to_string(),
            msg: e.to_string(),
        })?;
        let mut t = Trainer::new(cfg, data, dev)?;
        t.g = load_module(t.g, &dir.join("generator.bpk"))?;
        t.d = load_module(t.d, &dir.join("discriminator.bpk"))?;
        t.f = load_module(t.f, &dir.join("patch_f.bpk"))?;
        let load_opt =
            |o: ModuleOptimizer, name: &str, tag: String| -> Result<ModuleOptimizer, GanError> {
                let p = dir.join(name);
                let b = read_sealed(&p, &tag)?;
                o.from_bytes(Bytes::from_bytes_vec(b))
                    .map_err(|e| GanError::weights(&p, format!("{e:?}")))
            };
        let adam = || {
            AdamConfig::new()
                .with_beta_1(t.cfg.beta1 as f32)
                .with_beta_2(t.cfg.beta2 as f32)
                .with_epsilon(t.cfg.adam_eps as f32)
                .init()
        };
        t.opt_g = load_opt(adam(), "optim_g.bpk", optimizer_tag("g", &t.g))?;
        t.opt_d = load_opt(adam(), "optim_d.bpk", optimizer_tag("d", &t.d))?;
        t.opt_f = load_opt(adam(), "optim_f.bpk", optimizer_tag("f", &t.f))?;
        t.iter = st.iter;
        Ok(t)
    }
}

/// Keep only the log lines of iterations `<= iter` (after a resume), then append from there.
pub fn truncate_log(path: &Path, iter: u64) -> Result<(), GanError> {
    ogm::io::truncate_jsonl(path, "iter", iter).map_err(|e| GanError::io(path, e))
}

/// Append one JSON line.
pub fn append_jsonl(path: &Path, v: &impl Serialize) -> Result<(), GanError> {
    ogm::io::append_jsonl(path, v).map_err(|e| GanError::io(path, e))
}

/// Files a run folder holds.
pub fn run_paths(run: &Path) -> (PathBuf, PathBuf, PathBuf) {
    (
        run.join("losses.jsonl"),
        run.join("eval.jsonl"),
        run.join("samples"),
    )
}
