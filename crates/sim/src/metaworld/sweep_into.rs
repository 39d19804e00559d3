//! `sweep-into` (metaworld's `SawyerSweepIntoGoalEnvV3`, reward v2): push the puck into the
//! hole; the random vector holds the puck's start (redrawn until it is at least 15 cm from the
//! hole) and an unused goal jitter.

use super::{MwTask, Sawyer, hamacher_product, long_tail, norm, scipy_quat_from_matrix, sub};
use crate::error::Result;
use crate::physics::Physics;

pub struct SweepInto {
    obj: usize,
    obj_geom: usize,
    goal_site: usize,
    obj_init: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    Ok(Box::new(SweepInto {
        obj: p.body_id("obj")?,
        obj_geom: p.geom_id("objGeom")?,
        goal_site: p.site_id("goal")?,
        obj_init: [0.0; 3],
    }))
}

const GOAL: [f64; 3] = [0.0, 0.84, 0.02];
const OBJ_RADIUS: f64 = 0.02;
const TARGET_RADIUS: f64 = 0.05;

impl SweepInto {
    /// The task's own `_gripper_caging_reward` (it overrides the base's): y-caging by both pads
    /// (metaworld's `init_*_pad` are views of the current pad positions), x–z caging of the
    /// tool centre, and y-gripping once caged.
    fn caging(&self, p: &Physics, obj: [f64; 3], base: &Sawyer) -> f64 {
        let pad_success_margin = 0.05;
        let grip_success_margin = OBJ_RADIUS + 0.005;
        let xz_success_margin = 0.01;
        let tcp = base.tcp_center(p);
        let (left, right) = base.pads(p);
        let dy_left = left[1] - obj[1];
        let dy_right = obj[1] - right[1];
        let right_margin = ((obj[1] - right[1]).abs() - pad_success_margin).abs();
        let left_margin = ((obj[1] - left[1]).abs() - pad_success_margin).abs();
        let right_caging = long_tail(dy_right, OBJ_RADIUS, pad_success_margin, right_margin);
        let left_caging = long_tail(dy_left, OBJ_RADIUS, pad_success_margin, left_margin);
        let right_gripping = long_tail(dy_right, OBJ_RADIUS, grip_success_margin, right_margin);
        let left_gripping = long_tail(dy_left, OBJ_RADIUS, grip_success_margin, left_margin);
        let y_caging = hamacher_product(right_caging, left_caging);
        let y_gripping = hamacher_product(right_gripping, left_gripping);
        let xz = |v: [f64; 3]| [v[0], 0.0, v[2]];
        let margin = norm(sub(xz(self.obj_init), xz(base.init_tcp))) - xz_success_margin;
        let xz_caging = long_tail(
            norm(sub(xz(tcp), xz(obj))),
            0.0,
            xz_success_margin,
            margin.max(0.0),
        );
        let caging = hamacher_product(y_caging, xz_caging);
        let gripping = if caging > 0.95 { y_gripping } else { 0.0 };
        (caging + gripping) / 2.0
    }
}

impl MwTask for SweepInto {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, 0.6, 0.2]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (
            vec![-0.1, 0.6, 0.02, -0.001, 0.8399, 0.0199],
            vec![0.1, 0.7, 0.02, 0.001, 0.8401, 0.0201],
        )
    }

    fn accepts(&self, v: &[f64]) -> bool {
        norm([v[0] - GOAL[0], v[1] - GOAL[1], 0.0]) >= 0.15
    }

    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        let goal = self.goal_site;
        p.edit_model(|m| m.site_pos_mut()[goal] = GOAL);
        self.obj_init = [rand_vec[0], rand_vec[1], self.obj_init[2]];
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // The puck starts at the drawn x, y and the height it has after the hand reset.
        self.obj_init[2] = p.xpos(self.obj)[2];
        p.qpos_mut()[9..12].copy_from_slice(&self.obj_init);
        p.qvel_mut()[9..15].fill(0.0);
        p.forward();
        Ok(())
    }

    fn save(&self) -> Vec<f64> {
        self.obj_init.to_vec()
    }

    fn restore(&mut self, saved: &[f64]) {
        self.obj_init = [saved[0], saved[1], saved[2]];
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        pos.extend_from_slice(&p.xpos(self.obj));
        quat.extend_from_slice(&scipy_quat_from_matrix(&p.geom_xmat(self.obj_geom)));
    }

    fn evaluate(&self, p: &Physics, obs: &[f64], _action: &[f64], base: &Sawyer) -> (f64, bool) {
        let obj = [obs[4], obs[5], obs[6]];
        let target = [GOAL[0], GOAL[1], obj[2]];
        let obj_to_target = norm(sub(obj, target));
        let in_place = long_tail(
            obj_to_target,
            0.0,
            TARGET_RADIUS,
            norm(sub(self.obj_init, target)),
        );
        let grasped = self.caging(p, obj, base);
        let mut reward = 2.0 * grasped + 6.0 * hamacher_product(grasped, in_place);
        if obj_to_target < TARGET_RADIUS {
            reward = 10.0;
        }
        (reward, obj_to_target <= TARGET_RADIUS)
    }
}
