//! One error type for everything that can go wrong with a plan: reading, parsing, validating,
//! rasterizing. Every variant names where the plan came from (`file`: a path, or
//! `archive.tar.gz:member` for a plan inside an archive) so a user can find the culprit.

use std::io;

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: io::Error,
    },

    /// Syntax errors, missing keys, wrong types and numbers out of range (e.g. `1e999`), as
    /// serde_json reports them, with the 1-based line and column.
    #[error("{file}: malformed JSON at line {line}, column {column}: {msg}")]
    Json {
        file: String,
        line: usize,
        column: usize,
        msg: String,
    },

    /// The JSON is well-formed but a key's value breaks a rule of the format.
    #[error("{file}: key `{key}`: {msg}")]
    Invalid {
        file: String,
        key: &'static str,
        msg: String,
    },

    /// The archive itself is unreadable (not gzip, corrupt deflate stream, truncated, bad tar
    /// header). `member` is the member being read, or the last good one.
    #[error("{archive}: {msg} ({member})")]
    Archive {
        archive: String,
        member: String,
        msg: String,
    },

    /// A split list is missing or unreadable.
    #[error("{file}: {msg}")]
    Split { file: String, msg: String },

    /// The plan is valid but cannot be rasterized with these options.
    #[error("{file}: cannot rasterize: {msg}")]
    Raster { file: String, msg: String },
}

impl PlanError {
    pub(crate) fn invalid(file: &str, key: &'static str, msg: impl Into<String>) -> Self {
        PlanError::Invalid {
            file: file.to_string(),
            key,
            msg: msg.into(),
        }
    }

    pub(crate) fn json(file: &str, e: &serde_json::Error) -> Self {
        // serde_json appends " at line L column C" to its Display; keep only the message.
        let full = e.to_string();
        let msg = match full.rfind(" at line ") {
            Some(i) => full[..i].to_string(),
            None => full,
        };
        PlanError::Json {
            file: file.to_string(),
            line: e.line(),
            column: e.column(),
            msg,
        }
    }
}
