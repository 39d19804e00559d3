//! pbrl's learning library, on tch (libtorch). Its layout is its architecture:
//!
//! - [`agent`]: the RL agent: SAC, its networks and optimiser, the replay buffer D, and the k-NN
//!   state entropy of unsupervised pre-training;
//! - [`preference`]: learning a reward from preferences: segments, the query candidates D^cp,
//!   the preference buffer D^p, the teachers (scripted and human), the query selectors, the
//!   reward model r̂, and one query round ([`preference::feedback`]);
//! - [`methods`]: the backbones and plugins a run combines (`pbrl algos`), one module each;
//! - [`run`]: what a run is on disk: the configuration (its settings in `run::config`, how a
//!   preset, a file and overrides become one in `run::resolve`), the run folder and its logs
//!   (the one reader of run folders), checkpoints, TensorBoard events, evaluation videos;
//! - [`train`]: the training loop (Algorithm 2), which ties them together;
//! - [`study`]: analyses beside training: the coverage study, statistics, k-means;

pub mod agent;
pub mod error;
pub mod methods;
pub mod preference;
pub mod run;
pub mod study;
pub mod train;

pub use error::{PbrlError, Result};
