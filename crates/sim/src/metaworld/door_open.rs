//! `door-open` (metaworld's `SawyerDoorEnvV3`, reward version v2): pull the door open by its
//! handle; the door's position is the episode's random vector, the goal 0.3 m left and 0.45 m
//! in front of it.

use std::f64::consts::PI;

use super::{MwTask, Sawyer, hamacher_product, long_tail, norm, scipy_quat_from_matrix};
use crate::error::Result;
use crate::physics::Physics;

pub struct DoorOpen {
    door: usize,
    goal_site: usize,
    handle: usize,
    hinge_qpos: usize,
    hinge_dof: usize,
    target: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    let joint = p.joint_id("doorjoint")?;
    Ok(Box::new(DoorOpen {
        door: p.body_id("door")?,
        goal_site: p.site_id("goal")?,
        handle: p.geom_id("handle")?,
        hinge_qpos: p.joint_qposadr(joint),
        hinge_dof: p.joint_dofadr(joint),
        target: [0.0; 3],
    }))
}

impl MwTask for DoorOpen {
    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        let pos = [rand_vec[0], rand_vec[1], rand_vec[2]];
        self.target = [pos[0] - 0.3, pos[1] - 0.45, pos[2]];
        let (door, goal, target) = (self.door, self.goal_site, self.target);
        p.edit_model(|m| {
            m.body_pos_mut()[door] = pos;
            m.site_pos_mut()[goal] = target;
        });
    }

    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, 0.6, 0.2]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0, 0.85, 0.15], vec![0.1, 0.95, 0.15])
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // _set_obj_xyz(0): the door closed, at rest.
        p.qpos_mut()[self.hinge_qpos] = 0.0;
        p.qvel_mut()[self.hinge_dof] = 0.0;
        p.forward();
        Ok(())
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        pos.extend_from_slice(&p.geom_xpos(self.handle));
        quat.extend_from_slice(&scipy_quat_from_matrix(&p.geom_xmat(self.handle)));
    }

    fn evaluate(&self, p: &Physics, obs: &[f64], action: &[f64], _base: &Sawyer) -> (f64, bool) {
        let theta = p.qpos()[self.hinge_qpos];
        let grab = (action[3].clamp(-1.0, 1.0) + 1.0) / 2.0;
        let hand = [obs[0], obs[1], obs[2]];
        let door = [obs[4] - 0.05, obs[5], obs[6]];
        // A funnel-shaped floor around the handle keeps the hand from hitting it early.
        let threshold = 0.12;
        let radius = norm([hand[0] - door[0], hand[1] - door[1], 0.0]);
        let floor = if radius <= threshold {
            0.0
        } else {
            0.04 * (radius - threshold).ln() + 0.4
        };
        let above_floor = if hand[2] >= floor {
            1.0
        } else {
            long_tail(floor - hand[2], 0.0, 0.01, (floor / 2.0).max(0.0))
        };
        let offset = [
            hand[0] - door[0] - 0.05,
            hand[1] - door[1] - 0.03,
            hand[2] - door[2] + 0.01,
        ];
        let in_place = long_tail(norm(offset), 0.0, threshold / 2.0, 0.5);
        let ready = hamacher_product(above_floor, in_place);
        let door_angle = -theta;
        let opened = 0.2 * f64::from(u8::from(theta < -PI / 90.0))
            + 0.8 * long_tail(PI / 2.0 + PI / 6.0 - door_angle, 0.0, 0.5, PI / 3.0);
        let success = (obs[4] - self.target[0]).abs() <= 0.08;
        let reward = if success {
            10.0
        } else {
            2.0 * hamacher_product(ready, grab) + 8.0 * opened
        };
        (reward, success)
    }
}
