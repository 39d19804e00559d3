//! dm_control/suite/cheetah.py: the planar cheetah (run).
//!
//! Initial state: every limited joint uniform in its range, then 200 physics steps with zero
//! control to let it settle (through dm_control's `Physics.step(nstep=200)`), time reset to 0.
//! Control timestep = physics timestep = 0.01 s.

use super::rewards::{Sigmoid, Tolerance};
use super::{DmcTask, TaskDef, def};
use crate::error::Result;
use crate::physics::Physics;
use crate::rng::SimRng;

const RUN_SPEED: f64 = 10.0;

pub(crate) fn tasks() -> Vec<TaskDef> {
    vec![def("cheetah-run", "cheetah.xml", Cheetah::boxed, 0.01, 1)]
}

struct Cheetah {
    subtreelinvel: usize,
}

impl Cheetah {
    fn boxed(physics: &Physics) -> Result<Box<dyn DmcTask>> {
        Ok(Box::new(Cheetah {
            subtreelinvel: physics.sensor_range("torso_subtreelinvel")?.0,
        }))
    }
}

impl DmcTask for Cheetah {
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()> {
        // Every cheetah joint has one dof, so qpos index = joint index.
        for j in 0..physics.njnt() {
            if physics.model().jnt_limited()[j] {
                let [lo, hi] = physics.model().jnt_range()[j];
                let adr = physics.joint_qposadr(j);
                physics.qpos_mut()[adr] = rng.uniform(lo, hi);
            }
        }
        physics.step(200)?;
        physics.set_time(0.0);
        Ok(())
    }

    fn observation(&self, p: &Physics, out: &mut Vec<f64>) {
        out.extend_from_slice(&p.qpos()[1..]);
        out.extend_from_slice(p.qvel());
    }

    fn reward(&self, p: &Physics) -> f64 {
        Tolerance::bounds(RUN_SPEED, f64::INFINITY)
            .margin(RUN_SPEED)
            .value_at_margin(0.0)
            .sigmoid(Sigmoid::Linear)
            .eval(p.sensordata()[self.subtreelinvel])
    }
}
