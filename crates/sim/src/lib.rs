//! pbrl's environments: the DeepMind Control tasks (and, later, Meta-World) on MuJoCo 3.17,
//! with dm_control's physics settings, initial states, observations and rewards, and MuJoCo's
//! own renderer. No torch here.

pub mod assets;
pub mod dmc;
pub mod env;
pub mod error;
pub mod gridworld;
pub mod metaworld;
pub mod physics;
pub mod render;
pub mod rng;
pub mod xml;

pub use env::{Env, EnvSpec, EnvState, Hidden, OracleKey, Revealed, Transition};
pub use error::{Result, SimError};

/// Every task pbrl knows, as the CLI spells them.
pub fn task_names() -> Vec<&'static str> {
    let mut names = dmc::task_names();
    names.extend(metaworld::task_names());
    names
}

/// Whether `name` is a Meta-World task (success-rate evaluation, 500-step episodes).
pub fn is_metaworld(name: &str) -> bool {
    metaworld::task_names().contains(&name)
}

/// Builds the task `name` (e.g. `walker-walk`); unknown names get an error listing the known ones.
pub fn make(name: &str) -> Result<Box<dyn Env>> {
    if is_metaworld(name) {
        return Ok(Box::new(metaworld::MetaWorldEnv::new(name)?));
    }
    Ok(Box::new(dmc::DmcEnv::new(name)?))
}

/// [`make`] with cheap rendering (no shadows, no multisampling), for preference clips.
pub fn make_for_clips(name: &str) -> Result<Box<dyn Env>> {
    if is_metaworld(name) {
        return Ok(Box::new(metaworld::MetaWorldEnv::for_clips(name)?));
    }
    Ok(Box::new(dmc::DmcEnv::for_clips(name)?))
}
