//! pbrl's environments: the DeepMind Control tasks (and, later, Meta-World) on MuJoCo 3.17,
//! with dm_control's physics settings, initial states, observations and rewards, and MuJoCo's
//! own renderer. No torch here.

pub mod assets;
pub mod dmc;
pub mod env;
pub mod error;
pub mod physics;
pub mod render;
pub mod rng;
pub mod xml;

pub use env::{Env, EnvSpec, Hidden, OracleKey, Revealed, Transition};
pub use error::{Result, SimError};
