//! The errors of the simulation layer. Each says what was wrong, the value, and what to do.

use std::path::PathBuf;

/// Everything that can go wrong creating, stepping or rendering an environment.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("unknown task \"{name}\"; known: {}", known.join(", "))]
    UnknownTask {
        name: String,
        known: Vec<&'static str>,
    },

    #[error(
        "task models not found: {path} does not exist; run scripts/setup (it fills the cache), \
         or point PBRL_ASSETS at the folder that holds dm_control-1.0.50/ and metaworld-3.1.1/"
    )]
    AssetsMissing { path: PathBuf },

    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("MuJoCo could not load the model of {task}: {message}")]
    Model { task: String, message: String },

    #[error("model of {task} has no {kind} named \"{name}\"")]
    MissingName {
        task: String,
        kind: &'static str,
        name: String,
    },

    #[error("cannot edit the model XML of {task}: {message}")]
    XmlEdit { task: String, message: String },

    #[error("action has {got} values but {task} takes {expected}; pass one value per actuator")]
    ActionDim {
        task: String,
        expected: usize,
        got: usize,
    },

    #[error(
        "action[{index}] = {value} is outside [-1, 1] (or not a number); {task} takes actions in \
         [-1, 1]: clip or squash them (tanh) before stepping"
    )]
    ActionOutOfBounds {
        task: String,
        index: usize,
        value: f64,
    },

    #[error("{task}: step() called before reset(); call reset(seed) first")]
    NotReset { task: String },

    #[error("{task}: the episode ended after {steps} steps; call reset(seed) to start another")]
    EpisodeOver { task: String, steps: usize },

    #[error("{task}: physics state has {got} values, expected {expected} (mjSTATE_INTEGRATION)")]
    StateDim {
        task: String,
        expected: usize,
        got: usize,
    },

    #[error(
        "{task}: the simulation diverged at t = {time:.4} s ({what}); this usually means \
         unstable actions or a bad state: reset the episode"
    )]
    Diverged {
        task: String,
        time: f64,
        what: String,
    },

    #[error("{task}: could not find a non-contacting initial state after {attempts} attempts")]
    NoInitialState { task: String, attempts: usize },

    #[error(
        "rendering needs an OpenGL context and none could be made ({message}); install Mesa's \
         EGL (Debian: libegl1 libegl-mesa0 libgl1-mesa-dri, which scripts/setup does) or run on \
         a machine with a GPU driver"
    )]
    NoGl { message: String },

    #[error("render size {width}x{height} is invalid: {message}")]
    RenderSize {
        width: usize,
        height: usize,
        message: String,
    },

    #[error("unknown camera \"{name}\" for {task}; known: {}", known.join(", "))]
    UnknownCamera {
        task: String,
        name: String,
        known: Vec<String>,
    },
}

pub type Result<T, E = SimError> = std::result::Result<T, E>;
