//! The DeepMind Control suite tasks, as dm_control 1.0.50 defines them and dmc2gym wraps them
//! (frame skip 1, actions in [-1, 1] mapped to each actuator's range, the observation dict
//! flattened in its key order). One file per domain; the shaping helper lives in `rewards`.

pub mod cartpole;
pub mod cheetah;
pub mod humanoid;
pub mod quadruped;
pub mod randomizers;
pub mod rewards;
pub mod walker;

use std::path::Path;

use crate::env::{Env, EnvSpec, EnvState, Hidden, Transition};
use crate::error::{Result, SimError};
use crate::physics::Physics;
use crate::render::{Camera, Frame, Renderer};
use crate::rng::SimRng;
use crate::xml;

/// What a dm_control `Task` defines: the episode's initial state, the observation, the reward.
pub trait DmcTask: Send {
    /// `initialize_episode`, run between `mj_resetData` and `after_reset` (dm_control's
    /// `reset_context`).
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()>;
    /// `get_observation`, flattened in the dict's key order, appended to `out`.
    fn observation(&self, physics: &Physics, out: &mut Vec<f64>);
    /// `get_reward`.
    fn reward(&self, physics: &Physics) -> f64;
}

/// How a domain builds its model and task.
pub(crate) struct TaskDef {
    pub name: &'static str,
    /// `<domain>.xml` in the suite folder.
    pub xml_file: &'static str,
    /// Edits dm_control makes to the XML before compiling (quadruped's `make_model`).
    pub edit_xml: fn(&str, &str) -> Result<String>,
    pub make_task: fn(&Physics) -> Result<Box<dyn DmcTask>>,
    pub control_timestep: f64,
    pub substeps: usize,
}

fn no_edit(xml: &str, _task: &str) -> Result<String> {
    Ok(xml.to_string())
}

pub(crate) const fn def(
    name: &'static str,
    xml_file: &'static str,
    make_task: fn(&Physics) -> Result<Box<dyn DmcTask>>,
    control_timestep: f64,
    substeps: usize,
) -> TaskDef {
    TaskDef {
        name,
        xml_file,
        edit_xml: no_edit,
        make_task,
        control_timestep,
        substeps,
    }
}

/// Every DMC task pbrl ships, in the order `pbrl tasks` lists them.
fn registry() -> Vec<TaskDef> {
    let mut all = Vec::new();
    all.extend(walker::tasks());
    all.extend(cheetah::tasks());
    all.extend(quadruped::tasks());
    all.extend(humanoid::tasks());
    all.extend(cartpole::tasks());
    all
}

/// Names of the DMC tasks, e.g. `walker-walk`.
pub fn task_names() -> Vec<&'static str> {
    registry().iter().map(|d| d.name).collect()
}

/// Episode length of every DMC task: 1000 agent steps (B-Pref/dmc2gym, frame skip 1).
pub const EPISODE_LENGTH: usize = 1000;

/// A DMC task as an [`Env`].
pub struct DmcEnv {
    spec: EnvSpec,
    physics: Physics,
    task: Box<dyn DmcTask>,
    /// `(low, high)` of each actuator's control range, for dmc2gym's action mapping.
    ctrl_range: Vec<(f64, f64)>,
    /// Steps taken in the current episode; `None` before the first reset.
    steps: Option<usize>,
    /// Made on the first `render` call (and again when the size changes).
    renderer: Option<Renderer>,
}

impl DmcEnv {
    /// Builds task `name` (e.g. `walker-walk`) from the suite models in the asset cache.
    pub fn new(name: &str) -> Result<Self> {
        let suite = crate::assets::dm_control_suite()?;
        Self::from_suite(name, &suite)
    }

    /// The task with rendering made cheap for preference clips: lights cast no shadows,
    /// materials reflect nothing, no multisampling. Physics and observations are the task's
    /// own; only the pictures are plainer.
    pub fn for_clips(name: &str) -> Result<Self> {
        let suite = crate::assets::dm_control_suite()?;
        Self::from_suite_with(name, &suite, true)
    }

    pub fn from_suite(name: &str, suite: &Path) -> Result<Self> {
        Self::from_suite_with(name, suite, false)
    }

    fn from_suite_with(name: &str, suite: &Path, plain: bool) -> Result<Self> {
        let defs = registry();
        let Some(def) = defs.iter().find(|d| d.name == name) else {
            return Err(SimError::UnknownTask {
                name: name.to_string(),
                known: crate::task_names(),
            });
        };
        let path = suite.join(def.xml_file);
        let raw = std::fs::read_to_string(&path).map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
        let xml = (def.edit_xml)(&xml::inline_includes(&raw, name, suite)?, name)?;
        let mut physics = Physics::from_xml_string(name, &xml)?;
        if plain {
            physics.edit_model(crate::render::plain_rendering);
        }
        let task = (def.make_task)(&physics)?;
        let m = physics.model();
        let nu = m.ffi().nu as usize;
        let ctrl_range = m
            .actuator_ctrlrange()
            .iter()
            .take(nu)
            .map(|r| (r[0], r[1]))
            .collect();
        let mut obs = Vec::new();
        task.observation(&physics, &mut obs);
        let spec = EnvSpec {
            name: name.to_string(),
            observation_dim: obs.len(),
            action_dim: nu,
            action_low: -1.0,
            action_high: 1.0,
            episode_length: EPISODE_LENGTH,
            control_timestep: def.control_timestep,
            substeps: def.substeps,
        };
        Ok(DmcEnv {
            spec,
            physics,
            task,
            ctrl_range,
            steps: None,
            renderer: None,
        })
    }

    pub fn physics(&self) -> &Physics {
        &self.physics
    }

    pub fn physics_mut(&mut self) -> &mut Physics {
        &mut self.physics
    }

    /// The current observation.
    pub fn observation(&self) -> Vec<f64> {
        let mut obs = Vec::with_capacity(self.spec.observation_dim);
        self.task.observation(&self.physics, &mut obs);
        obs
    }

    /// The true reward of the current state (the last action's, as dm_control computes it).
    pub(crate) fn reward(&self) -> f64 {
        self.task.reward(&self.physics)
    }

    /// Puts the simulation in a given integration state (see [`crate::physics::STATE_SPEC`])
    /// and starts counting a new episode from it: for parity tests and replays.
    pub fn set_physics_state(&mut self, state: &[f64]) -> Result<Vec<f64>> {
        self.physics.set_state(state)?;
        self.steps = Some(0);
        Ok(self.observation())
    }

    /// Validates an agent action and writes dmc2gym's mapping of it into `ctrl`.
    fn apply_action(&mut self, action: &[f64]) -> Result<()> {
        self.spec.check_action(action)?;
        let ctrl = self.physics.ctrl_mut();
        for ((c, &a), &(lo, hi)) in ctrl.iter_mut().zip(action).zip(&self.ctrl_range) {
            // dmc2gym's _convert_action: [-1, 1] -> [0, 1] -> [lo, hi].
            *c = (a + 1.0) / 2.0 * (hi - lo) + lo;
        }
        Ok(())
    }
}

impl Env for DmcEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        let mut rng = SimRng::seed_from(seed);
        self.physics.reset();
        self.task.initialize_episode(&mut self.physics, &mut rng)?;
        self.physics.after_reset();
        self.steps = Some(0);
        Ok(self.observation())
    }

    fn step(&mut self, action: &[f64]) -> Result<Transition> {
        let steps = self.spec.next_step(self.steps)?;
        self.apply_action(action)?;
        if let Err(e) = self.physics.step(self.spec.substeps) {
            self.steps = Some(self.spec.episode_length);
            return Err(e);
        }
        self.steps = Some(steps);
        Ok(Transition {
            observation: self.observation(),
            done: steps >= self.spec.episode_length,
            hidden: Hidden::seal(self.reward(), None),
        })
    }

    fn save_state(&self) -> EnvState {
        EnvState {
            physics: self.physics.state(),
            steps: self.steps,
        }
    }

    fn restore_state(&mut self, state: &EnvState) -> Result<()> {
        self.physics.set_state(&state.physics)?;
        self.steps = state.steps;
        Ok(())
    }

    fn render(&mut self, width: usize, height: usize, camera: &Camera) -> Result<Frame> {
        Renderer::render_cached(&mut self.renderer, &mut self.physics, width, height, camera)
    }
}

/// `row · R` for a row vector and MuJoCo's row-major 3×3 `xmat`: numpy's `v.dot(frame)`.
pub(crate) fn row_times_mat(v: [f64; 3], m: &[f64; 9]) -> [f64; 3] {
    [
        v[0] * m[0] + v[1] * m[3] + v[2] * m[6],
        v[0] * m[1] + v[1] * m[4] + v[2] * m[7],
        v[0] * m[2] + v[1] * m[5] + v[2] * m[8],
    ]
}
