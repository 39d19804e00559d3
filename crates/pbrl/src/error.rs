//! The errors of the learning library. Each names the bad value or file and what to do.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PbrlError {
    #[error(transparent)]
    Sim(#[from] pbrl_sim::SimError),

    #[error("invalid configuration:\n{}", .0.iter().map(|e| format!("  - {e}")).collect::<Vec<_>>().join("\n"))]
    Config(Vec<String>),

    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },

    #[error("run directory {path}: {message}")]
    RunDir { path: PathBuf, message: String },

    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),

    #[error("device \"{0}\" is not available: {1}")]
    Device(String, String),

    #[error("human teacher ({path}): {message}")]
    Human { path: PathBuf, message: String },
}

pub type Result<T, E = PbrlError> = std::result::Result<T, E>;

/// `map_err` helper for I/O on a path.
pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> PbrlError {
    let path = path.into();
    move |source| PbrlError::Io { path, source }
}

/// Adds a config problem in the form every check reports it, "key = value: must be allowed",
/// to `errs` unless `ok`.
pub fn need(errs: &mut Vec<String>, ok: bool, key: &str, value: String, allowed: &str) {
    if !ok {
        errs.push(format!("{key} = {value}: must be {allowed}"));
    }
}
