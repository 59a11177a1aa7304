use std::path::PathBuf;

/// An error reading a line-oriented text file (CARMEN logs, g2o/TORO graphs): the file could not
/// be read, or one line did not parse (named by its 1-based number, with what was expected).
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
}
