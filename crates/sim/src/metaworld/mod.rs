//! Meta-World manipulation tasks (metaworld 3.1.1's v3 environments) on the same MuJoCo layer:
//! the Sawyer arm whose end effector follows a mocap body (action = xyz delta × 1/100 and a
//! gripper effort, all in [−1, 1]), frame skip 5 (gymnasium's `do_simulation`: plain `mj_step`s
//! then `mj_rnePostConstraint`; the mocap weld's reference acceleration formed as metaworld's
//! MuJoCo 3.3.0 forms it, [`WeldReference::WithoutJdotQdot`]), 500-step episodes, and the
//! 39-dim observation: hand position, gripper opening, up to 14 object numbers (position +
//! quaternion per object), the previous frame's 18 numbers, and the goal (zeros: the benchmarks
//! run Meta-World partially observable, as `SawyerXYZEnv` does by default and
//! B-Pref/PEBBLE/QPA's `make_metaworld_env` leaves it).
//!
//! Object and goal positions come from each task's reset space, drawn from the `reset` seed
//! (Meta-World 3.1.1's own `reset(seed=)` ignores its seed; here the seed decides the episode).
//! One file per task on the shared base.

pub mod button_press;
pub mod door_open;
pub mod door_unlock;
pub mod drawer_open;
pub mod hammer;
pub mod sweep_into;
pub mod window_open;

use std::path::{Path, PathBuf};

use crate::dmc::rewards::{Sigmoid, Tolerance};
use crate::env::{Env, EnvSpec, EnvState, Hidden, Transition};
use crate::error::{Result, SimError};
use crate::physics::{Physics, WeldReference};
use crate::render::{Camera, Frame, Renderer};
use crate::rng::SimRng;

/// Agent steps per episode (`max_path_length`).
pub const EPISODE_LENGTH: usize = 500;
/// Physics steps per agent step.
pub const FRAME_SKIP: usize = 5;
/// Mocap displacement per unit of action (`action_scale`).
const ACTION_SCALE: f64 = 1.0 / 100.0;
/// `SawyerXYZEnv._HAND_SPACE`: the hand part of the observation is clipped to it.
const HAND_LOW: [f64; 3] = [-0.525, 0.348, -0.0525];
const HAND_HIGH: [f64; 3] = [0.525, 1.025, 0.7];
/// Observation layout: 18 current + 18 previous + 3 goal.
pub const OBS_DIM: usize = 39;
const FRAME_DIM: usize = 18;
const OBJ_DIM: usize = 14;

/// What a Meta-World task adds to the Sawyer base.
pub trait MwTask: Send {
    /// `hand_low`/`hand_high`: the mocap target is clipped to these.
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]);
    fn hand_init_pos(&self) -> [f64; 3];
    /// `_random_reset_space` (low, high).
    fn reset_space(&self) -> (Vec<f64>, Vec<f64>);
    /// Whether a drawn object/goal vector is usable (sweep-into redraws until the object is far
    /// enough from the goal).
    fn accepts(&self, _rand_vec: &[f64]) -> bool {
        true
    }
    /// The model edits of `reset_model` (bodies and sites moved to the episode's positions).
    /// They are made before the hand reset: metaworld's `reset` runs `reset_model` twice, the
    /// second time after `mj_resetData` on a model the first call already edited, so the hand
    /// settles, and stale positions are read, with the edits in place.
    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]);
    /// The rest of `reset_model`, after the hand reset: joint positions, episode constants,
    /// and `mj_forward` where metaworld calls it (through `set_state`).
    fn reset_model(&mut self, p: &mut Physics, base: &Sawyer) -> Result<()>;
    /// The task's own episode constants, for checkpoints; [`MwTask::restore`] puts them back
    /// (after [`MwTask::place`] has re-made the model edits).
    fn save(&self) -> Vec<f64> {
        Vec::new()
    }
    fn restore(&mut self, _saved: &[f64]) {}
    /// Object positions and quaternions (`_get_pos_objects`, `_get_quat_objects`).
    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>);
    /// `evaluate_state`: (reward, success) of the clipped observation after `action`.
    fn evaluate(&self, p: &Physics, obs: &[f64], action: &[f64], base: &Sawyer) -> (f64, bool);
}

/// The Sawyer base's named parts and per-episode constants.
pub struct Sawyer {
    hand: usize,
    left_pad: usize,
    right_pad: usize,
    right_claw: usize,
    left_claw: usize,
    right_tip: usize,
    left_tip: usize,
    /// `tcp_center` when the hand reset ended (`init_tcp`).
    pub init_tcp: [f64; 3],
}

impl Sawyer {
    fn new(p: &Physics) -> Result<Self> {
        Ok(Sawyer {
            hand: p.body_id("hand")?,
            left_pad: p.body_id("leftpad")?,
            right_pad: p.body_id("rightpad")?,
            right_claw: p.body_id("rightclaw")?,
            left_claw: p.body_id("leftclaw")?,
            right_tip: p.site_id("rightEndEffector")?,
            left_tip: p.site_id("leftEndEffector")?,
            init_tcp: [0.0; 3],
        })
    }

    /// The midpoint of the two fingertips (`tcp_center`).
    pub fn tcp_center(&self, p: &Physics) -> [f64; 3] {
        let (r, l) = (p.site_xpos(self.right_tip), p.site_xpos(self.left_tip));
        std::array::from_fn(|i| (r[i] + l[i]) / 2.0)
    }

    /// The finger pads' positions (`get_body_com("leftpad")`, `…("rightpad")`). metaworld's
    /// `init_left_pad`/`init_right_pad` are views of these, so they too are the current ones.
    pub fn pads(&self, p: &Physics) -> ([f64; 3], [f64; 3]) {
        (p.xpos(self.left_pad), p.xpos(self.right_pad))
    }

    /// `SawyerXYZEnv._gripper_caging_reward` (desired gripper effort 1): how well the fingers
    /// surround `obj` (left/right in y, the tool centre in x–z) and grip it.
    pub fn caging_reward(&self, p: &Physics, action: &[f64], obj: [f64; 3], c: Caging) -> f64 {
        let (left, right) = self.pads(p);
        let pad_y = [left[1], right[1]];
        let caging_lr: Vec<f64> = pad_y
            .iter()
            .map(|&y| {
                let to_obj = (y - obj[1]).abs();
                let to_init = (y - c.obj_init[1]).abs();
                let margin = (to_init - c.pad_success_thresh).abs();
                long_tail(to_obj, c.obj_radius, c.pad_success_thresh, margin)
            })
            .collect();
        let caging_y = hamacher_product(caging_lr[0], caging_lr[1]);
        let tcp = self.tcp_center(p);
        let xz = |v: [f64; 3]| [v[0], 0.0, v[2]];
        let xz_margin = norm(sub(xz(c.obj_init), xz(self.init_tcp))) - c.xz_thresh;
        let caging_xz = long_tail(
            norm(sub(xz(tcp), xz(obj))),
            0.0,
            c.xz_thresh,
            xz_margin.max(0.0),
        );
        let gripper_closed = action[3].clamp(0.0, 1.0);
        let caging = hamacher_product(caging_y, caging_xz);
        let gripping = if caging > 0.97 { gripper_closed } else { 0.0 };
        let mut out = hamacher_product(caging, gripping);
        if c.high_density {
            out = (out + caging) / 2.0;
        }
        out
    }

    /// Hand position, gripper opening (finger distance / 0.1, clipped to [0, 1]), objects.
    fn frame(&self, p: &Physics, task: &dyn MwTask) -> [f64; FRAME_DIM] {
        let mut f = [0.0; FRAME_DIM];
        f[..3].copy_from_slice(&p.xpos(self.hand));
        f[3] = (norm(sub(p.xpos(self.right_claw), p.xpos(self.left_claw))) / 0.1).clamp(0.0, 1.0);
        let (mut pos, mut quat) = (Vec::new(), Vec::new());
        task.objects(p, &mut pos, &mut quat);
        let mut at = 4;
        for (x, q) in pos.chunks(3).zip(quat.chunks(4)) {
            for &v in x.iter().chain(q) {
                if at < 4 + OBJ_DIM {
                    f[at] = v;
                    at += 1;
                }
            }
        }
        f
    }
}

/// The arguments of [`Sawyer::caging_reward`] besides the action and object position.
#[derive(Debug, Clone, Copy)]
pub struct Caging {
    pub obj_init: [f64; 3],
    pub obj_radius: f64,
    pub pad_success_thresh: f64,
    pub xz_thresh: f64,
    pub high_density: bool,
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// metaworld's `reward_utils.hamacher_product`: a·b / (a + b − a·b), 0 when both are 0.
pub fn hamacher_product(a: f64, b: f64) -> f64 {
    let denom = a + b - a * b;
    if denom > 0.0 { a * b / denom } else { 0.0 }
}

/// metaworld's `reward_utils.tolerance` with the long-tail sigmoid (value 0.1 at the margin),
/// the only one these tasks use. Same function as dm_control's.
pub fn long_tail(x: f64, lower: f64, upper: f64, margin: f64) -> f64 {
    Tolerance::bounds(lower, upper)
        .margin(margin)
        .sigmoid(Sigmoid::LongTail)
        .eval(x)
}

/// scipy's `Rotation.from_matrix(m).as_quat()` for a rotation matrix (row-major), in scipy's
/// (x, y, z, w) order and with its choice of sign (the largest of the diagonal and the trace
/// decides which component is computed first).
pub fn scipy_quat_from_matrix(m: &[f64; 9]) -> [f64; 4] {
    let at = |i: usize, j: usize| m[3 * i + j];
    let trace = at(0, 0) + at(1, 1) + at(2, 2);
    let decision = [at(0, 0), at(1, 1), at(2, 2), trace];
    let mut choice = 0;
    for k in 1..4 {
        if decision[k] > decision[choice] {
            choice = k;
        }
    }
    let mut q = [0.0; 4];
    if choice != 3 {
        let i = choice;
        let j = (i + 1) % 3;
        let k = (j + 1) % 3;
        q[i] = 1.0 - decision[3] + 2.0 * at(i, i);
        q[j] = at(j, i) + at(i, j);
        q[k] = at(k, i) + at(i, k);
        q[3] = at(k, j) - at(j, k);
    } else {
        q[0] = at(2, 1) - at(1, 2);
        q[1] = at(0, 2) - at(2, 0);
        q[2] = at(1, 0) - at(0, 1);
        q[3] = 1.0 + decision[3];
    }
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// Names of the Meta-World tasks, as the CLI spells them.
pub fn task_names() -> Vec<&'static str> {
    registry().iter().map(|t| t.name).collect()
}

/// A task: its CLI name, its model (relative to the metaworld assets folder), its constructor.
struct TaskDef {
    name: &'static str,
    xml: &'static str,
    make: fn(&Physics) -> Result<Box<dyn MwTask>>,
}

fn registry() -> Vec<TaskDef> {
    vec![
        TaskDef {
            name: "button-press",
            xml: "sawyer_xyz/sawyer_button_press.xml",
            make: button_press::make,
        },
        TaskDef {
            name: "door-open",
            xml: "sawyer_xyz/sawyer_door_pull.xml",
            make: door_open::make,
        },
        TaskDef {
            name: "door-unlock",
            xml: "sawyer_xyz/sawyer_door_lock.xml",
            make: door_unlock::make,
        },
        TaskDef {
            name: "drawer-open",
            xml: "sawyer_xyz/sawyer_drawer.xml",
            make: drawer_open::make,
        },
        TaskDef {
            name: "window-open",
            xml: "sawyer_xyz/sawyer_window_horizontal.xml",
            make: window_open::make,
        },
        TaskDef {
            name: "sweep-into",
            xml: "sawyer_xyz/sawyer_table_with_hole.xml",
            make: sweep_into::make,
        },
        TaskDef {
            name: "hammer",
            xml: "sawyer_xyz/sawyer_hammer.xml",
            make: hammer::make,
        },
    ]
}

/// The metaworld asset folder (`…/metaworld-3.1.1`), checked to exist.
pub fn assets_dir() -> Result<PathBuf> {
    let dir = crate::assets::assets_root()
        .join(format!("metaworld-{}", crate::assets::METAWORLD_VERSION));
    if dir.join("sawyer_xyz").is_dir() {
        Ok(dir)
    } else {
        Err(SimError::AssetsMissing { path: dir })
    }
}

/// A recorded simulator situation: what [`MetaWorldEnv::set_situation`] restores.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Situation {
    pub rand_vec: Vec<f64>,
    pub init_tcp: [f64; 3],
    pub time: f64,
    pub qpos: Vec<f64>,
    pub qvel: Vec<f64>,
    pub ctrl: Vec<f64>,
    pub qacc_warmstart: Vec<f64>,
    pub mocap_pos: [f64; 3],
    pub mocap_quat: [f64; 4],
    /// The previous frame (18 numbers).
    pub prev: Vec<f64>,
    /// The task's episode constants in the order of its checkpoint (`MwTask::save`); empty
    /// keeps the ones the reset from `rand_vec` computed.
    pub constants: Vec<f64>,
}

/// A Meta-World task as an [`Env`].
pub struct MetaWorldEnv {
    spec: EnvSpec,
    physics: Physics,
    task: Box<dyn MwTask>,
    base: Sawyer,
    prev: [f64; FRAME_DIM],
    rand_vec: Vec<f64>,
    mocap_low: [f64; 3],
    mocap_high: [f64; 3],
    steps: Option<usize>,
    renderer: Option<Renderer>,
}

impl MetaWorldEnv {
    pub fn new(name: &str) -> Result<Self> {
        Self::from_assets(name, &assets_dir()?)
    }

    /// The task with rendering made cheap for preference clips (as `DmcEnv::for_clips`): no
    /// light casts a shadow, no material reflects, no multisampling. Physics, rewards and
    /// observations are the task's own.
    pub fn for_clips(name: &str) -> Result<Self> {
        Self::build(name, &assets_dir()?, |m| {
            prepare_model(m);
            crate::render::plain_rendering(m);
        })
    }

    pub fn from_assets(name: &str, assets: &Path) -> Result<Self> {
        Self::build(name, assets, prepare_model)
    }

    fn build(
        name: &str,
        assets: &Path,
        edit: impl FnOnce(&mut mujoco_rs::prelude::MjModel),
    ) -> Result<Self> {
        let Some(def) = registry().into_iter().find(|d| d.name == name) else {
            return Err(SimError::UnknownTask {
                name: name.to_string(),
                known: crate::task_names(),
            });
        };
        let mut physics = Physics::from_xml_file(name, &assets.join(def.xml), edit)?;
        // The mocap weld that drives the hand moves it as on metaworld's pinned MuJoCo 3.3.0.
        physics.set_weld_reference(WeldReference::WithoutJdotQdot);
        let task = (def.make)(&physics)?;
        let base = Sawyer::new(&physics)?;
        let (lo, hi) = task.hand_bounds();
        let spec = EnvSpec {
            name: name.to_string(),
            observation_dim: OBS_DIM,
            action_dim: 4,
            action_low: -1.0,
            action_high: 1.0,
            episode_length: EPISODE_LENGTH,
            control_timestep: physics.timestep() * FRAME_SKIP as f64,
            substeps: FRAME_SKIP,
        };
        Ok(MetaWorldEnv {
            spec,
            physics,
            task,
            base,
            prev: [0.0; FRAME_DIM],
            rand_vec: Vec::new(),
            mocap_low: lo,
            mocap_high: hi,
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

    /// Starts an episode with the given object/goal vector (what the seed draws in `reset`):
    /// gymnasium's `mj_resetData`, then the hand reset (50 × `do_simulation` holding the mocap
    /// at the start position, gripper open) and the task's `reset_model`.
    pub fn reset_with(&mut self, rand_vec: &[f64]) -> Result<Vec<f64>> {
        self.place(rand_vec);
        self.physics.reset_data();
        let hand = self.task.hand_init_pos();
        for _ in 0..50 {
            self.physics.mocap_pos_mut()[0] = hand;
            self.physics.mocap_quat_mut()[0] = [1.0, 0.0, 1.0, 0.0];
            self.physics.ctrl_mut().copy_from_slice(&[-1.0, 1.0]);
            self.physics.step_plain(FRAME_SKIP)?;
        }
        self.base.init_tcp = self.base.tcp_center(&self.physics);
        self.task.reset_model(&mut self.physics, &self.base)?;
        let frame = self.base.frame(&self.physics, self.task.as_ref());
        self.prev = frame;
        self.steps = Some(0);
        Ok(self.observation(&frame, &frame))
    }

    /// Moves the task's bodies and sites to the positions of `rand_vec` (a model edit, which
    /// copies the model) unless they are there already: restoring states of one episode, as clip
    /// rendering does for every frame, edits nothing.
    fn place(&mut self, rand_vec: &[f64]) {
        if self.rand_vec != rand_vec {
            self.task.place(&mut self.physics, rand_vec);
            self.rand_vec = rand_vec.to_vec();
        }
    }

    /// Puts the env in a recorded situation (for parity tests against metaworld, whose MuJoCo
    /// version lays out its state vector differently): a reset with the recorded object/goal
    /// vector, then the recorded simulator quantities, `init_tcp` and previous frame, and
    /// `mj_forward`.
    pub fn set_situation(&mut self, s: &Situation) -> Result<()> {
        self.reset_with(&s.rand_vec)?;
        if !s.constants.is_empty() {
            let want = self.task.save().len();
            if s.constants.len() != want {
                return Err(SimError::StateDim {
                    task: self.spec.name.clone(),
                    expected: want,
                    got: s.constants.len(),
                });
            }
            self.task.restore(&s.constants);
        }
        let p = &mut self.physics;
        p.set_time(s.time);
        p.qpos_mut().copy_from_slice(&s.qpos);
        p.qvel_mut().copy_from_slice(&s.qvel);
        p.ctrl_mut().copy_from_slice(&s.ctrl);
        p.qacc_warmstart_mut().copy_from_slice(&s.qacc_warmstart);
        p.mocap_pos_mut()[0] = s.mocap_pos;
        p.mocap_quat_mut()[0] = s.mocap_quat;
        p.forward();
        self.prev.copy_from_slice(&s.prev[..FRAME_DIM]);
        self.base.init_tcp = s.init_tcp;
        Ok(())
    }

    /// The second half of [`Env::step`], after the physics: `mj_forward` (Meta-World moves goal
    /// sites in mjData, which it recomputes), then the observation from this frame and the
    /// previous one (which this frame replaces), the reward and success of a step with `action`
    /// that ended in the simulator's present state. The own-pin parity test asks it for states
    /// that metaworld's MuJoCo stepped to.
    pub fn observe_step(&mut self, action: &[f64]) -> (Vec<f64>, Hidden) {
        self.physics.forward();
        let frame = self.base.frame(&self.physics, self.task.as_ref());
        let obs = self.clipped(&frame);
        self.prev = frame;
        let (reward, success) = self.task.evaluate(&self.physics, &obs, action, &self.base);
        (obs, Hidden::seal(reward, Some(success)))
    }

    /// `init_tcp` of the current episode.
    pub fn init_tcp(&self) -> [f64; 3] {
        self.base.init_tcp
    }

    fn observation(&self, current: &[f64; FRAME_DIM], prev: &[f64; FRAME_DIM]) -> Vec<f64> {
        let mut obs = Vec::with_capacity(OBS_DIM);
        obs.extend_from_slice(current);
        obs.extend_from_slice(prev);
        obs.extend_from_slice(&[0.0; 3]); // partially observable: the goal is hidden
        obs
    }

    /// The step's observation, clipped to the observation space as `step` does.
    fn clipped(&self, current: &[f64; FRAME_DIM]) -> Vec<f64> {
        let mut obs = self.observation(current, &self.prev);
        for part in [0, FRAME_DIM] {
            for i in 0..3 {
                obs[part + i] = obs[part + i].clamp(HAND_LOW[i], HAND_HIGH[i]);
            }
            obs[part + 3] = obs[part + 3].clamp(-1.0, 1.0);
        }
        obs
    }
}

/// The model as metaworld 3.1.1 simulates it: its MuJoCo (3.3.0) found one contact point per
/// convex pair, solved all constraints as one system and ran up to 50 convex-collision
/// iterations, where MuJoCo 3.17 by default finds several points (multi-CCD), splits the solver
/// into islands and stops at 35; all three are set back. Then
/// `reset_mocap_welds`.
fn prepare_model(model: &mut mujoco_rs::prelude::MjModel) {
    use mujoco_rs::mujoco_c::mjtDisableBit;
    let opt = model.opt_mut();
    opt.disableflags |= mjtDisableBit::mjDSBL_MULTICCD as i32 | mjtDisableBit::mjDSBL_ISLAND as i32;
    opt.ccd_iterations = 50; // 3.3.0's default (3.17's is 35)
    reset_mocap_welds(model);
}

/// `SawyerMocapBase.reset_mocap_welds`: every weld gets data (0,0,0, 0,0,0, −1,0,0,0, 5):
/// anchor, relative position, relative quaternion, torque scale.
fn reset_mocap_welds(model: &mut mujoco_rs::prelude::MjModel) {
    use mujoco_rs::mujoco_c::mjtEq;
    let welds: Vec<usize> = model
        .eq_type()
        .iter()
        .enumerate()
        .filter(|(_, t)| **t as i32 == mjtEq::mjEQ_WELD as i32)
        .map(|(i, _)| i)
        .collect();
    // SAFETY: `eq_data` is plain numeric data of a model this function owns exclusively (it runs
    // before any `MjData` is made from it); writing numbers changes no sizes or addresses.
    #[allow(unsafe_code)]
    let data = unsafe { model.eq_data_mut() };
    for i in welds {
        let d = &mut data[i];
        d[..11].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0]);
    }
}

impl Env for MetaWorldEnv {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64) -> Result<Vec<f64>> {
        let mut rng = SimRng::seed_from(seed);
        let (low, high) = self.task.reset_space();
        loop {
            let rand_vec: Vec<f64> = low
                .iter()
                .zip(&high)
                .map(|(&l, &h)| rng.uniform(l, h))
                .collect();
            if self.task.accepts(&rand_vec) {
                return self.reset_with(&rand_vec);
            }
        }
    }

    fn step(&mut self, action: &[f64]) -> Result<Transition> {
        let steps = self.spec.next_step(self.steps)?;
        self.spec.check_action(action)?;
        // set_xyz_action: the mocap moves by action·scale, clipped to the task's hand bounds.
        let mocap = &mut self.physics.mocap_pos_mut()[0];
        for i in 0..3 {
            mocap[i] =
                (mocap[i] + action[i] * ACTION_SCALE).clamp(self.mocap_low[i], self.mocap_high[i]);
        }
        self.physics.mocap_quat_mut()[0] = [1.0, 0.0, 1.0, 0.0];
        self.physics
            .ctrl_mut()
            .copy_from_slice(&[action[3], -action[3]]);
        if let Err(e) = self.physics.step_plain(FRAME_SKIP) {
            self.steps = Some(self.spec.episode_length);
            return Err(e);
        }
        let (observation, hidden) = self.observe_step(action);
        self.steps = Some(steps);
        Ok(Transition {
            observation,
            done: steps >= self.spec.episode_length,
            hidden,
        })
    }

    fn save_state(&self) -> EnvState {
        // Integration state, then the previous frame, init_tcp, the object/goal vector and the
        // task's own constants (all fixed-size for a task).
        let mut v = self.physics.state();
        v.extend_from_slice(&self.prev);
        v.extend_from_slice(&self.base.init_tcp);
        v.extend_from_slice(&self.rand_vec);
        v.extend(self.task.save());
        EnvState {
            physics: v,
            steps: self.steps,
        }
    }

    fn restore_state(&mut self, state: &EnvState) -> Result<()> {
        let n = self.physics.state_size();
        let k = self.task.reset_space().0.len();
        let v = &state.physics;
        if v.len() < n + FRAME_DIM + 3 + k {
            return Err(SimError::StateDim {
                task: self.spec.name.clone(),
                expected: n + FRAME_DIM + 3 + k,
                got: v.len(),
            });
        }
        self.place(&v[n + FRAME_DIM + 3..n + FRAME_DIM + 3 + k]);
        self.task.restore(&v[n + FRAME_DIM + 3 + k..]);
        self.physics.set_state_plain(&v[..n])?;
        self.prev.copy_from_slice(&v[n..n + FRAME_DIM]);
        self.base.init_tcp = [v[n + FRAME_DIM], v[n + FRAME_DIM + 1], v[n + FRAME_DIM + 2]];
        self.steps = state.steps;
        Ok(())
    }

    /// metaworld's "corner" camera: the arm, the object and the goal side on.
    fn view_camera(&self) -> Camera {
        Camera::Named("corner".into())
    }

    fn render(&mut self, width: usize, height: usize, camera: &Camera) -> Result<Frame> {
        let mut frame =
            Renderer::render_cached(&mut self.renderer, &mut self.physics, width, height, camera)?;
        // metaworld's corner cameras look at the table upside down (its users flip the
        // pictures); show them upright.
        if matches!(camera, Camera::Named(n) if n.starts_with("corner")) {
            let row = 3 * frame.width;
            let flipped: Vec<u8> = frame.rgb.chunks(row).rev().flatten().copied().collect();
            frame.rgb = flipped;
        }
        Ok(frame)
    }
}
