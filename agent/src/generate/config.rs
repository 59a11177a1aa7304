//! `configs/generate/*.json`: the generator's config and the simulator config it names.
use super::*;

/// `configs/generate/*.json`. Unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateConfig {
    #[serde(default)]
    pub name: String,
    /// Master seed of the dataset.
    pub seed: u64,
    /// Simulator config: a path (relative to this file) or an inline simulator config.
    pub sim: SimRef,
    #[serde(default)]
    pub augment: AugmentParams,
    #[serde(default)]
    pub frontier: FrontierParams,
    /// One episode per agent and plan.
    pub agents: Vec<AgentSpec>,
    /// Fraction of plans put in the test split when no official split lists are found.
    #[serde(default = "default_test_fraction")]
    pub test_fraction: f64,
}

pub(super) fn default_test_fraction() -> f64 {
    0.3
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SimRef {
    Path(String),
    Inline(Box<SimConfig>),
}

/// A generator config with its simulator config loaded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Resolved {
    pub config: GenerateConfig,
    pub sim: SimConfig,
}

impl GenerateConfig {
    pub fn from_json(text: &str, source: &Path) -> Result<Resolved, AgentError> {
        let config: GenerateConfig = serde_json::from_str(text).map_err(|e| AgentError::File {
            path: source.to_path_buf(),
            msg: format!("line {} column {}: {e}", e.line(), e.column()),
        })?;
        let sim = config.sim.resolve(source)?;
        let r = Resolved { config, sim };
        r.validate()?;
        Ok(r)
    }

    pub fn load(path: &Path) -> Result<Resolved, AgentError> {
        Self::from_json(&read_text(path)?, path)
    }
}

/// A config file's text; the error names the file.
pub(crate) fn read_text(path: &Path) -> Result<String, AgentError> {
    std::fs::read_to_string(path).map_err(|source| AgentError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl SimRef {
    /// The simulator config: validated if inline, loaded if a path (relative to `source`, the
    /// file that names it); errors are under the key `sim`.
    pub fn resolve(&self, source: &Path) -> Result<SimConfig, AgentError> {
        match self {
            SimRef::Inline(s) => {
                s.validate().map_err(|e| AgentError::Config {
                    key: "sim".into(),
                    msg: e.to_string(),
                })?;
                Ok((**s).clone())
            }
            SimRef::Path(p) => {
                let path = source.parent().unwrap_or(Path::new(".")).join(p);
                SimConfig::load(&path).map_err(|e| AgentError::Config {
                    key: "sim".into(),
                    msg: format!("{} (resolved to {}): {e}", p, path.display()),
                })
            }
        }
    }
}

impl Resolved {
    pub fn validate(&self) -> Result<(), AgentError> {
        let c = &self.config;
        let bad = |key: String, msg: String| Err(AgentError::Config { key, msg });
        if c.agents.is_empty() {
            return bad("agents".into(), "expected at least one agent".into());
        }
        if c.agents.len() > 1000 {
            return bad(
                "agents".into(),
                format!("expected at most 1000 agents, got {}", c.agents.len()),
            );
        }
        for (i, a) in c.agents.iter().enumerate() {
            PolicyKind::parse(&a.policy).map_err(|e| AgentError::Config {
                key: format!("agents[{i}].policy"),
                msg: e.to_string(),
            })?;
            if a.steps == 0 || a.steps > 1_000_000 {
                return bad(
                    format!("agents[{i}].steps"),
                    format!("expected 1..=1000000 steps, got {}", a.steps),
                );
            }
            if !(a.severity.is_finite() && a.severity >= 0.0) {
                return bad(
                    format!("agents[{i}].severity"),
                    format!("expected a number >= 0, got {}", a.severity),
                );
            }
        }
        if !(0.0..=1.0).contains(&c.test_fraction) {
            return bad(
                "test_fraction".into(),
                format!("expected 0..=1, got {}", c.test_fraction),
            );
        }
        c.augment.validate()?;
        let f = &c.frontier;
        if f.replan_every == 0 {
            return bad("frontier.replan_every".into(), "expected at least 1".into());
        }
        if !(f.size_weight.is_finite()
            && f.size_weight >= 0.0
            && f.inflation_penalty >= 0.0
            && f.blacklist_radius >= 0.0)
        {
            return bad(
                "frontier".into(),
                "expected finite, non-negative size_weight, inflation_penalty and blacklist_radius"
                    .into(),
            );
        }
        Ok(())
    }
}
