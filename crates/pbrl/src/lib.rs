//! pbrl's learning library, on tch (libtorch). Its layout is its architecture, in layers, each
//! importing only the ones below it (docs/design.md draws them):
//!
//! - [`io`]: run I/O at the bottom: checkpoint files, the names of a run folder's files,
//!   TensorBoard events, evaluation videos;
//! - [`agent`]: the RL agent: SAC, its networks and optimiser, the replay buffer D, and the k-NN
//!   state entropy of unsupervised pre-training;
//! - [`preference`]: learning a reward from preferences: segments, the query candidates D^cp,
//!   the preference buffer D^p, the teachers (scripted and human), the query selectors and the
//!   reward model r̂;
//! - [`config`]: the settings of a run: the core sections (each component's settings type
//!   beside it), presets, Table 10, and the key utilities; generic over the methods' sections;
//! - [`methods`]: the backbones and plugins a run combines (`pbrl algos`), one folder each with
//!   its settings, and the run config of this build, [`Config`];
//! - [`run`]: what a run is on disk: how a preset, a file and overrides become one config
//!   ([`run::resolve`]), the run folder and its logs, and run folders as reports read them;
//! - [`study`]: analyses beside training: the coverage study, statistics, k-means;
//! - [`train`]: the training loop (Algorithm 2) on top, and one query round
//!   ([`train::feedback`]).

pub mod agent;
pub mod config;
pub mod error;
pub mod io;
pub mod methods;
pub mod preference;
pub mod run;
pub mod study;
pub mod train;

pub use error::{PbrlError, Result};
pub use methods::Config;
