use std::path::PathBuf;

/// Everything that can go wrong reading or writing a map. Every variant names the file; YAML
/// problems also name the key, its line when it can be found, and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum MapIoError {
    #[error("{action} {}: {source}", path.display())]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not valid YAML: {message}", path.display())]
    YamlSyntax { path: PathBuf, message: String },
    #[error("{}{at}: key `{key}`: {problem}", path.display())]
    Key {
        path: PathBuf,
        key: String,
        /// `" line N"` when the key was found in the text, else empty.
        at: String,
        problem: String,
    },
    #[error("{}: key `image` names {}, which {why}", yaml.display(), image.display())]
    MissingImage {
        yaml: PathBuf,
        image: PathBuf,
        /// "does not exist", or "is not a regular file" (a folder, a device).
        why: &'static str,
    },
    #[error("{}: {problem}", path.display())]
    Image { path: PathBuf, problem: String },
    #[error("{}: {problem}", path.display())]
    Invalid { path: PathBuf, problem: String },
}

impl MapIoError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        MapIoError::Io {
            action,
            path: path.into(),
            source,
        }
    }

    pub(crate) fn image(path: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        MapIoError::Image {
            path: path.into(),
            problem: problem.into(),
        }
    }

    pub(crate) fn invalid(path: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        MapIoError::Invalid {
            path: path.into(),
            problem: problem.into(),
        }
    }
}
