//! The MuJoCo layer: a compiled model with its data, stepped exactly as dm_control's
//! `mujoco.Physics` steps it, with named accessors for the tasks.

use mujoco_rs::mujoco_c::{
    _mjtObjBase as Obj, mjtConstraint, mjtDisableBit, mjtEq, mjtIntegrator, mjtJoint, mjtState,
    mjtWarning,
};
use mujoco_rs::prelude::*;

use crate::error::{Result, SimError};

/// Joint types, as the randomisers need them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Free,
    Ball,
    Slide,
    Hinge,
}

/// The physics state that [`Physics::state`] / [`Physics::set_state`] move around:
/// MuJoCo's `mjSTATE_INTEGRATION` (time, qpos, qvel, act, warm-start, controls, applied forces,
/// mocap, user data), everything the next step depends on.
pub const STATE_SPEC: u32 = mjtState::mjSTATE_INTEGRATION as u32;

const WARNINGS: usize = mjtWarning::mjNWARNING as usize;
const WARNING_NAMES: [&str; WARNINGS] = [
    "inertia",
    "contact buffer full",
    "constraint buffer full",
    "bad qpos",
    "bad qvel",
    "bad qacc",
    "bad ctrl",
];

/// MuJoCo writes `MUJOCO_LOG.TXT` into the working directory on every warning; pbrl turns
/// warnings into errors instead (and MuJoCo still prints them), so switch the file off, once,
/// before the first model is loaded.
fn quiet_log_file() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let mut config = mujoco_rs::wrappers::mj_logging::log_config();
        config.set_logto_file(false);
        // SAFETY: runs once, before any model exists in this process (every model is made
        // through `Physics::from_xml_string`, which calls this first), so no other thread is
        // using MuJoCo.
        #[allow(unsafe_code)]
        unsafe {
            mujoco_rs::wrappers::mj_logging::set_log_config(config)
        };
    });
}

/// The reference acceleration the constraint solver gives connect and weld equalities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WeldReference {
    /// MuJoCo 3.17's: `aref = −B·v − K·imp·r − J̇·q̇`, the constraint's velocity-product term
    /// included.
    #[default]
    Engine,
    /// MuJoCo 3.3.0's (metaworld 3.1.1's pin): `aref = −B·v − K·imp·r`, without `J̇·q̇`. Every
    /// other constraint row is the same in both versions.
    WithoutJdotQdot,
}

pub struct Physics {
    task: String,
    data: MjData<Box<MjModel>>,
    weld_reference: WeldReference,
}

impl Physics {
    /// Compiles `xml` (includes already inlined) for task `task`, and runs `after_reset` as
    /// dm_control's `Physics` constructor does.
    pub fn from_xml_string(task: &str, xml: &str) -> Result<Self> {
        quiet_log_file();
        let model = MjModel::from_xml_string(xml).map_err(|e| SimError::Model {
            task: task.to_string(),
            message: e.to_string(),
        })?;
        let data = MjData::new(Box::new(model));
        let mut physics = Physics {
            task: task.to_string(),
            data,
            weld_reference: WeldReference::Engine,
        };
        physics.after_reset();
        Ok(physics)
    }

    /// Compiles the model file `path` (its includes, meshes and textures are found relative to
    /// it, as MuJoCo does) for task `task`, lets `edit` change the compiled model before the data
    /// is made, and runs `mj_forward`. No dm_control reset conventions: for Meta-World.
    pub fn from_xml_file(
        task: &str,
        path: &std::path::Path,
        edit: impl FnOnce(&mut MjModel),
    ) -> Result<Self> {
        quiet_log_file();
        let mut model = MjModel::from_xml(path).map_err(|e| SimError::Model {
            task: task.to_string(),
            message: format!("{}: {e}", path.display()),
        })?;
        edit(&mut model);
        let mut data = MjData::new(Box::new(model));
        data.forward();
        Ok(Physics {
            task: task.to_string(),
            data,
            weld_reference: WeldReference::Engine,
        })
    }

    /// Changes the compiled model in place (Meta-World moves bodies and sites per episode). The
    /// data keeps its state; the model is swapped for an edited copy (same sizes).
    pub fn edit_model(&mut self, edit: impl FnOnce(&mut MjModel)) {
        let mut model = Box::new(self.data.model().clone());
        edit(&mut model);
        let _old = self.data.swap_model(model);
    }

    pub fn task(&self) -> &str {
        &self.task
    }

    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    pub(crate) fn data_mut(&mut self) -> &mut MjData<Box<MjModel>> {
        &mut self.data
    }

    pub fn timestep(&self) -> f64 {
        self.data.model_opt().timestep
    }

    // --- dm_control's stepping -------------------------------------------------------------

    /// `Physics.step(nstep)` with dm_control's default `legacy_step=True`: finish the step begun
    /// by the last `mj_step1` with `mj_step2`, take `nstep - 1` full steps, then `mj_step1`, so
    /// positions and velocities in `mjData` (xpos, xmat, sensors) match the new state when the
    /// task reads its observation. RK4 models take `nstep` full steps and then `mj_step1`.
    pub fn step(&mut self, nstep: usize) -> Result<()> {
        let before = self.warning_counts();
        if self.data.model_opt().integrator == mjtIntegrator::mjINT_RK4 as i32 {
            for _ in 0..nstep {
                self.data.step();
            }
        } else {
            self.data.step2();
            for _ in 1..nstep {
                self.data.step();
            }
        }
        self.data.step1();
        self.check_invalid_state(&before)
    }

    /// One plain `mj_step`, nothing else: the baseline that benchmarks compare the env against.
    pub fn mj_step_raw(&mut self) {
        self.data.step();
    }

    fn warning_counts(&self) -> [i32; WARNINGS] {
        std::array::from_fn(|i| self.data.warning()[i].number)
    }

    /// dm_control's `check_invalid_state`: any MuJoCo warning raised during the step (bad
    /// acceleration, singular inertia, contact buffer full, …) is a diverged simulation.
    fn check_invalid_state(&self, before: &[i32; WARNINGS]) -> Result<()> {
        let after = self.warning_counts();
        let new: Vec<&str> = (0..WARNINGS)
            .filter(|&i| after[i] > before[i])
            .map(|i| WARNING_NAMES[i])
            .collect();
        if new.is_empty() {
            return Ok(());
        }
        Err(SimError::Diverged {
            task: self.task.clone(),
            time: self.data.time(),
            what: format!("MuJoCo warned: {}", new.join(", ")),
        })
    }

    /// dm_control's `Physics.reset`: `mj_resetData`, then `mj_forward` with actuation disabled
    /// (so mass matrix and kinematics are valid for a task that steps during initialisation).
    pub fn reset(&mut self) {
        self.data.reset();
        self.after_reset();
    }

    /// `Physics.after_reset`: `mj_forward` with actuation disabled (there is no meaningful
    /// control yet), as `reset_context` does on exit.
    pub fn after_reset(&mut self) {
        let flag = mjtDisableBit::mjDSBL_ACTUATION as i32;
        let old = self.data.model_opt().disableflags;
        self.data.model_opt_mut().disableflags = old | flag;
        self.data.forward();
        self.data.model_opt_mut().disableflags = old;
    }

    /// The integration state (see [`STATE_SPEC`]).
    pub fn state(&self) -> Vec<f64> {
        self.data.state(STATE_SPEC).into_vec()
    }

    pub fn state_size(&self) -> usize {
        self.data.model().state_size(STATE_SPEC)
    }

    /// Restores an integration state and recomputes everything derived from it, as a reset does.
    pub fn set_state(&mut self, state: &[f64]) -> Result<()> {
        self.write_state(state)?;
        self.after_reset();
        Ok(())
    }

    fn write_state(&mut self, state: &[f64]) -> Result<()> {
        let expected = self.state_size();
        if state.len() != expected {
            return Err(SimError::StateDim {
                task: self.task.clone(),
                expected,
                got: state.len(),
            });
        }
        self.data
            .set_state(state, STATE_SPEC)
            .map_err(|e| SimError::Model {
                task: self.task.clone(),
                message: e.to_string(),
            })
    }

    /// Restores an integration state and runs a plain `mj_forward` (gymnasium's `set_state`).
    pub fn set_state_plain(&mut self, state: &[f64]) -> Result<()> {
        self.write_state(state)?;
        self.data.forward();
        Ok(())
    }

    // --- names -----------------------------------------------------------------------------

    fn id(&self, obj: Obj, kind: &'static str, name: &str) -> Result<usize> {
        self.model()
            .name_to_id(obj, name)
            .ok_or_else(|| SimError::MissingName {
                task: self.task.clone(),
                kind,
                name: name.to_string(),
            })
    }

    pub fn body_id(&self, name: &str) -> Result<usize> {
        self.id(Obj::mjOBJ_BODY, "body", name)
    }

    pub fn joint_id(&self, name: &str) -> Result<usize> {
        self.id(Obj::mjOBJ_JOINT, "joint", name)
    }

    pub fn site_id(&self, name: &str) -> Result<usize> {
        self.id(Obj::mjOBJ_SITE, "site", name)
    }

    pub fn geom_id(&self, name: &str) -> Result<usize> {
        self.id(Obj::mjOBJ_GEOM, "geom", name)
    }

    pub fn camera_names(&self) -> Vec<String> {
        (0..self.model().ffi().ncam as usize)
            .filter_map(|i| {
                self.model()
                    .id_to_name(Obj::mjOBJ_CAMERA, i)
                    .map(str::to_string)
            })
            .collect()
    }

    pub fn camera_id(&self, name: &str) -> Option<usize> {
        self.model().name_to_id(Obj::mjOBJ_CAMERA, name)
    }

    /// `(adr, dim)` of sensor `name` in `sensordata`.
    pub fn sensor_range(&self, name: &str) -> Result<(usize, usize)> {
        let id = self.id(Obj::mjOBJ_SENSOR, "sensor", name)?;
        let m = self.model();
        Ok((m.sensor_adr()[id] as usize, m.sensor_dim()[id] as usize))
    }

    /// Sensor ids whose type is one of `types`, in id order.
    pub fn sensors_of_type(&self, types: &[mujoco_rs::mujoco_c::mjtSensor]) -> Vec<String> {
        let m = self.model();
        m.sensor_type()
            .iter()
            .enumerate()
            .filter(|(_, t)| types.contains(t))
            .filter_map(|(i, _)| m.id_to_name(Obj::mjOBJ_SENSOR, i).map(str::to_string))
            .collect()
    }

    pub fn joint_kind(&self, id: usize) -> JointKind {
        match self.model().jnt_type()[id] {
            mjtJoint::mjJNT_FREE => JointKind::Free,
            mjtJoint::mjJNT_BALL => JointKind::Ball,
            mjtJoint::mjJNT_SLIDE => JointKind::Slide,
            mjtJoint::mjJNT_HINGE => JointKind::Hinge,
        }
    }

    pub fn joint_qposadr(&self, id: usize) -> usize {
        self.model().jnt_qposadr()[id] as usize
    }

    pub fn joint_dofadr(&self, id: usize) -> usize {
        self.model().jnt_dofadr()[id] as usize
    }

    pub fn njnt(&self) -> usize {
        self.model().ffi().njnt as usize
    }

    // --- data accessors ----------------------------------------------------------------------

    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        self.data.qpos_mut()
    }
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        self.data.qvel_mut()
    }
    pub fn act(&self) -> &[f64] {
        self.data.act()
    }
    pub fn ctrl(&self) -> &[f64] {
        self.data.ctrl()
    }
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        self.data.ctrl_mut()
    }
    pub fn sensordata(&self) -> &[f64] {
        self.data.sensordata()
    }
    pub fn xpos(&self, body: usize) -> [f64; 3] {
        self.data.xpos()[body]
    }
    pub fn xmat(&self, body: usize) -> [f64; 9] {
        self.data.xmat()[body]
    }
    pub fn xmat_all(&self) -> &[[f64; 9]] {
        self.data.xmat()
    }
    pub fn subtree_com(&self, body: usize) -> [f64; 3] {
        self.data.subtree_com()[body]
    }
    pub fn ncon(&self) -> usize {
        self.data.ncon().max(0) as usize
    }
    pub fn mocap_pos_mut(&mut self) -> &mut [[f64; 3]] {
        self.data.mocap_pos_mut()
    }
    pub fn mocap_quat_mut(&mut self) -> &mut [[f64; 4]] {
        self.data.mocap_quat_mut()
    }
    pub fn qacc_warmstart_mut(&mut self) -> &mut [f64] {
        self.data.qacc_warmstart_mut()
    }
    pub fn xquat(&self, body: usize) -> [f64; 4] {
        self.data.xquat()[body]
    }
    pub fn site_xpos(&self, site: usize) -> [f64; 3] {
        self.data.site_xpos()[site]
    }
    pub fn geom_xpos(&self, geom: usize) -> [f64; 3] {
        self.data.geom_xpos()[geom]
    }
    pub fn geom_xmat(&self, geom: usize) -> [f64; 9] {
        self.data.geom_xmat()[geom]
    }
    /// `mj_resetData` alone (no forward): gymnasium's `MujocoEnv.reset`.
    pub fn reset_data(&mut self) {
        self.data.reset();
    }
    /// `mj_forward`.
    pub fn forward(&mut self) {
        self.data.forward();
    }
    /// gymnasium's `do_simulation`: `n` plain `mj_step`s, then `mj_rnePostConstraint` (so
    /// `cacc`, `cfrc_int`, `cfrc_ext` are current). MuJoCo warnings are a diverged simulation.
    /// With [`WeldReference::WithoutJdotQdot`] each step is `mj_step1`, the connect and weld
    /// rows' reference set back to MuJoCo 3.3.0's, `mj_step2` (the same step otherwise: Euler,
    /// whose `mj_step` is exactly those two halves).
    pub fn step_plain(&mut self, n: usize) -> Result<()> {
        let before = self.warning_counts();
        for _ in 0..n {
            match self.weld_reference {
                WeldReference::Engine => self.data.step(),
                WeldReference::WithoutJdotQdot => {
                    self.data.step1();
                    self.drop_weld_jdot_qdot();
                    self.data.step2();
                }
            }
        }
        self.data.rne_post_constraint();
        self.check_invalid_state(&before)
    }

    /// Which reference acceleration connect and weld equalities get from now on.
    pub fn set_weld_reference(&mut self, reference: WeldReference) {
        self.weld_reference = reference;
    }

    /// After `mj_step1` (which ends in `mj_referenceConstraint`): every connect or weld row's
    /// `efc_aref` becomes `−B·efc_vel − K·imp·efc_pos` from the row's own `efc_KBIP`, which is
    /// MuJoCo 3.3.0's reference for them; MuJoCo 3.17's subtracts `J̇·q̇` besides.
    fn drop_weld_jdot_qdot(&mut self) {
        let neq = usize::try_from(self.data.model().ffi().neq).unwrap_or(0);
        let eq_type_ptr = self.data.model().ffi().eq_type;
        let nefc = usize::try_from(self.data.ffi().nefc).unwrap_or(0);
        if nefc == 0 || neq == 0 {
            return; // no rows (and the arrays may not be allocated)
        }
        // SAFETY: `mj_step1` has just filled the first `nefc` entries of efc_type, efc_id,
        // efc_pos, efc_vel, efc_aref and (4 per row) efc_KBIP, arrays MuJoCo allocated in this
        // data's arena; the model's eq_type holds `neq` entries. Nothing else holds a reference
        // into them while `&mut self` is held, and the rows are changed in place, not resized.
        #[allow(unsafe_code)]
        unsafe {
            let eq_type = std::slice::from_raw_parts(eq_type_ptr, neq);
            let d = self.data.ffi_mut();
            let kind = std::slice::from_raw_parts(d.efc_type, nefc);
            let id = std::slice::from_raw_parts(d.efc_id, nefc);
            let pos = std::slice::from_raw_parts(d.efc_pos, nefc);
            let vel = std::slice::from_raw_parts(d.efc_vel, nefc);
            let kbip = std::slice::from_raw_parts(d.efc_KBIP, 4 * nefc);
            let aref = std::slice::from_raw_parts_mut(d.efc_aref, nefc);
            for i in 0..nefc {
                if kind[i] != mjtConstraint::mjCNSTR_EQUALITY as i32 {
                    continue;
                }
                let weld = usize::try_from(id[i])
                    .ok()
                    .and_then(|e| eq_type.get(e))
                    .is_some_and(|&t| {
                        t == mjtEq::mjEQ_CONNECT as i32 || t == mjtEq::mjEQ_WELD as i32
                    });
                if weld {
                    let (k, b, imp) = (kbip[4 * i], kbip[4 * i + 1], kbip[4 * i + 2]);
                    aref[i] = -b * vel[i] - k * imp * pos[i];
                }
            }
        }
    }
    pub fn set_time(&mut self, t: f64) {
        self.data.set_time(t);
    }
    pub fn time(&self) -> f64 {
        self.data.time()
    }
}
