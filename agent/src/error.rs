use std::path::PathBuf;

/// Everything that can go wrong in the agent crate, each naming what was expected.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(
        "unknown policy {0:?}: expected \"random\", \"uniform\", \"frontier\" or \"learned:PATH\""
    )]
    UnknownPolicy(String),
    #[error("config key {key}: {msg}")]
    Config { key: String, msg: String },
    #[error("{path}: {msg}")]
    File { path: PathBuf, msg: String },
    #[error("erroneous and clean maps are not in the same frame: {0}")]
    FrameMismatch(String),
    #[error("plan {plan}: simulator: {msg}")]
    Sim { plan: String, msg: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A weight file's checksum trailer (`ogm::io::seal`) refused it.
    #[error(transparent)]
    Seal(#[from] ogm::io::SealError),
}
