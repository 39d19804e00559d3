//! dm_control/suite/walker.py: the planar walker (stand, walk, run).
//!
//! Initial state: `randomize_limited_and_rotational_joints` (limited hinges and slides uniform
//! in range, the unlimited root hinge uniform in [-π, π]), then dm_control's `after_reset`.
//! Control timestep 0.025 s = 10 physics steps of 0.0025 s.

use super::rewards::{Sigmoid, Tolerance};
use super::{DmcTask, TaskDef, def, randomizers};
use crate::error::Result;
use crate::physics::Physics;
use crate::rng::SimRng;

const STAND_HEIGHT: f64 = 1.2;
const WALK_SPEED: f64 = 1.0;
const RUN_SPEED: f64 = 8.0;

pub(crate) fn tasks() -> Vec<TaskDef> {
    vec![
        def(
            "walker-stand",
            "walker.xml",
            |p| PlanarWalker::boxed(p, 0.0),
            0.025,
            10,
        ),
        def(
            "walker-walk",
            "walker.xml",
            |p| PlanarWalker::boxed(p, WALK_SPEED),
            0.025,
            10,
        ),
        def(
            "walker-run",
            "walker.xml",
            |p| PlanarWalker::boxed(p, RUN_SPEED),
            0.025,
            10,
        ),
    ]
}

struct PlanarWalker {
    move_speed: f64,
    torso: usize,
    /// `sensordata` index of `torso_subtreelinvel`'s x component.
    subtreelinvel: usize,
}

impl PlanarWalker {
    fn boxed(physics: &Physics, move_speed: f64) -> Result<Box<dyn DmcTask>> {
        Ok(Box::new(PlanarWalker {
            move_speed,
            torso: physics.body_id("torso")?,
            subtreelinvel: physics.sensor_range("torso_subtreelinvel")?.0,
        }))
    }

    fn torso_height(&self, p: &Physics) -> f64 {
        p.xpos(self.torso)[2]
    }
}

impl DmcTask for PlanarWalker {
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()> {
        randomizers::randomize_limited_and_rotational_joints(physics, rng);
        Ok(())
    }

    fn observation(&self, p: &Physics, out: &mut Vec<f64>) {
        // orientations: xmat[1:, ['xx', 'xz']]
        for m in &p.xmat_all()[1..] {
            out.extend([m[0], m[2]]);
        }
        out.push(self.torso_height(p));
        out.extend_from_slice(p.qvel());
    }

    fn reward(&self, p: &Physics) -> f64 {
        let standing = Tolerance::bounds(STAND_HEIGHT, f64::INFINITY)
            .margin(STAND_HEIGHT / 2.0)
            .eval(self.torso_height(p));
        let upright = (1.0 + p.xmat(self.torso)[8]) / 2.0;
        let stand_reward = (3.0 * standing + upright) / 4.0;
        if self.move_speed == 0.0 {
            return stand_reward;
        }
        let move_reward = Tolerance::bounds(self.move_speed, f64::INFINITY)
            .margin(self.move_speed / 2.0)
            .value_at_margin(0.5)
            .sigmoid(Sigmoid::Linear)
            .eval(p.sensordata()[self.subtreelinvel]);
        stand_reward * (5.0 * move_reward + 1.0) / 6.0
    }
}
