//! pbrl's learning library, on tch (libtorch): networks, SAC, the replay buffer, run folders
//! and checkpoints, and the training loop. The PbRL parts (preferences, reward models, teachers,
//! queries, PPE) plug into this loop.

pub mod adam;
pub mod candidates;
pub mod checkpoint;
pub mod config;
pub mod coverage;
pub mod error;
pub mod feedback;
pub mod human;
pub mod kmeans;
pub mod knn;
pub mod morse;
pub mod nn;
pub mod ppe;
pub mod preference;
pub mod query;
pub mod replay;
pub mod reward;
pub mod run;
pub mod sac;
pub mod segments;
pub mod stats;
pub mod teacher;
pub mod tensorboard;
pub mod train;
pub mod video;

pub use error::{PbrlError, Result};
