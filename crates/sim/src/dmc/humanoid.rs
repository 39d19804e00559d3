//! dm_control/suite/humanoid.py: the 21-joint humanoid (stand).
//!
//! Initial state: `randomize_limited_and_rotational_joints` (limited hinges uniform in range, the
//! free root's orientation from a normalised uniform draw, its position left at the model's),
//! repeated with `after_reset` until no contact is penetrating. Control timestep 0.025 s = 5
//! physics steps of 0.005 s.

use super::rewards::{Sigmoid, Tolerance};
use super::{DmcTask, TaskDef, def, randomizers, row_times_mat};
use crate::error::{Result, SimError};
use crate::physics::Physics;
use crate::rng::SimRng;

const STAND_HEIGHT: f64 = 1.4;
const MAX_INIT_ATTEMPTS: usize = 10_000;

pub(crate) fn tasks() -> Vec<TaskDef> {
    vec![def(
        "humanoid-stand",
        "humanoid.xml",
        |p| Humanoid::boxed(p, 0.0),
        0.025,
        5,
    )]
}

struct Humanoid {
    move_speed: f64,
    torso: usize,
    head: usize,
    /// left_hand, left_foot, right_hand, right_foot: the order of `extremities()`.
    limbs: [usize; 4],
    com_vel: usize,
}

impl Humanoid {
    fn boxed(p: &Physics, move_speed: f64) -> Result<Box<dyn DmcTask>> {
        Ok(Box::new(Humanoid {
            move_speed,
            torso: p.body_id("torso")?,
            head: p.body_id("head")?,
            limbs: [
                p.body_id("left_hand")?,
                p.body_id("left_foot")?,
                p.body_id("right_hand")?,
                p.body_id("right_foot")?,
            ],
            com_vel: p.sensor_range("torso_subtreelinvel")?.0,
        }))
    }

    fn com_velocity<'a>(&self, p: &'a Physics) -> &'a [f64] {
        &p.sensordata()[self.com_vel..self.com_vel + 3]
    }
}

impl DmcTask for Humanoid {
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()> {
        for _ in 0..MAX_INIT_ATTEMPTS {
            randomizers::randomize_limited_and_rotational_joints(physics, rng);
            physics.after_reset();
            if physics.ncon() == 0 {
                return Ok(());
            }
        }
        Err(SimError::NoInitialState {
            task: physics.task().to_string(),
            attempts: MAX_INIT_ATTEMPTS,
        })
    }

    fn observation(&self, p: &Physics, out: &mut Vec<f64>) {
        out.extend_from_slice(&p.qpos()[7..]); // joint_angles: skip the free root
        out.push(p.xpos(self.head)[2]); // head_height
        let frame = p.xmat(self.torso);
        let torso = p.xpos(self.torso);
        for &limb in &self.limbs {
            let x = p.xpos(limb);
            out.extend(row_times_mat(
                [x[0] - torso[0], x[1] - torso[1], x[2] - torso[2]],
                &frame,
            ));
        }
        out.extend([frame[6], frame[7], frame[8]]); // torso_vertical: zx, zy, zz
        out.extend_from_slice(self.com_velocity(p));
        out.extend_from_slice(p.qvel());
    }

    fn reward(&self, p: &Physics) -> f64 {
        let standing = Tolerance::bounds(STAND_HEIGHT, f64::INFINITY)
            .margin(STAND_HEIGHT / 4.0)
            .eval(p.xpos(self.head)[2]);
        let upright = Tolerance::bounds(0.9, f64::INFINITY)
            .sigmoid(Sigmoid::Linear)
            .margin(1.9)
            .value_at_margin(0.0)
            .eval(p.xmat(self.torso)[8]);
        let stand_reward = standing * upright;
        let ctrl = p.ctrl();
        let small = Tolerance::bounds(0.0, 0.0)
            .margin(1.0)
            .value_at_margin(0.0)
            .sigmoid(Sigmoid::Quadratic);
        let small_control = ctrl.iter().map(|&c| small.eval(c)).sum::<f64>() / ctrl.len() as f64;
        let small_control = (4.0 + small_control) / 5.0;
        let v = self.com_velocity(p);
        if self.move_speed == 0.0 {
            let still = Tolerance::bounds(0.0, 0.0).margin(2.0);
            let dont_move = (still.eval(v[0]) + still.eval(v[1])) / 2.0;
            small_control * stand_reward * dont_move
        } else {
            let speed = v[0].hypot(v[1]);
            let mv = Tolerance::bounds(self.move_speed, f64::INFINITY)
                .margin(self.move_speed)
                .value_at_margin(0.0)
                .sigmoid(Sigmoid::Linear)
                .eval(speed);
            small_control * stand_reward * (5.0 * mv + 1.0) / 6.0
        }
    }
}
