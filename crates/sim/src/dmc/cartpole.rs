//! dm_control/suite/cartpole.py: swing-up (one pole, smooth reward). A fast task for demos and
//! tests.
//!
//! Initial state: cart at 0.01·N(0,1), pole at π + 0.01·N(0,1) (hanging down), all velocities
//! 0.01·N(0,1). RK4, control timestep = physics timestep = 0.01 s.

use std::f64::consts::PI;

use super::rewards::{Sigmoid, Tolerance};
use super::{DmcTask, TaskDef, def};
use crate::error::Result;
use crate::physics::Physics;
use crate::rng::SimRng;

pub(crate) fn tasks() -> Vec<TaskDef> {
    vec![def(
        "cartpole-swingup",
        "cartpole.xml",
        Balance::boxed,
        0.01,
        1,
    )]
}

struct Balance {
    slider: usize,
    hinge: usize,
}

impl Balance {
    fn boxed(physics: &Physics) -> Result<Box<dyn DmcTask>> {
        let slider = physics.joint_qposadr(physics.joint_id("slider")?);
        let hinge = physics.joint_qposadr(physics.joint_id("hinge_1")?);
        Ok(Box::new(Balance { slider, hinge }))
    }
}

impl DmcTask for Balance {
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()> {
        physics.qpos_mut()[self.slider] = 0.01 * rng.normal();
        physics.qpos_mut()[self.hinge] = PI + 0.01 * rng.normal();
        for v in physics.qvel_mut() {
            *v = 0.01 * rng.normal();
        }
        Ok(())
    }

    fn observation(&self, p: &Physics, out: &mut Vec<f64>) {
        // bounded_position: cart position, then xmat[2:, ['zz', 'xz']] of each pole.
        out.push(p.qpos()[self.slider]);
        for m in &p.xmat_all()[2..] {
            out.extend([m[8], m[2]]);
        }
        out.extend_from_slice(p.qvel());
    }

    fn reward(&self, p: &Physics) -> f64 {
        let poles = &p.xmat_all()[2..];
        let upright = poles.iter().map(|m| (m[8] + 1.0) / 2.0).sum::<f64>() / poles.len() as f64;
        let centered = (1.0
            + Tolerance::bounds(0.0, 0.0)
                .margin(2.0)
                .eval(p.qpos()[self.slider]))
            / 2.0;
        let small_control = Tolerance::bounds(0.0, 0.0)
            .margin(1.0)
            .value_at_margin(0.0)
            .sigmoid(Sigmoid::Quadratic)
            .eval(p.ctrl()[0]);
        let small_control = (4.0 + small_control) / 5.0;
        let small_velocity = p.qvel()[1..]
            .iter()
            .map(|&w| Tolerance::bounds(0.0, 0.0).margin(5.0).eval(w))
            .fold(f64::INFINITY, f64::min);
        let small_velocity = (1.0 + small_velocity) / 2.0;
        upright * small_control * small_velocity * centered
    }
}
