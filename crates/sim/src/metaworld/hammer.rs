//! `hammer` (metaworld's `SawyerHammerEnvV3`, reward v2): pick up the hammer and drive the
//! nail in; the hammer's start is the episode's random vector.

use super::{Caging, MwTask, Sawyer, long_tail, norm, sub};
use crate::error::Result;
use crate::physics::Physics;

pub struct Hammer {
    box_body: usize,
    goal_site: usize,
    hammer: usize,
    nail: usize,
    nail_qpos: usize,
    hammer_init: [f64; 3],
    target: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    let nail_joint = p.joint_id("NailSlideJoint")?;
    Ok(Box::new(Hammer {
        box_body: p.body_id("box")?,
        goal_site: p.site_id("goal")?,
        hammer: p.body_id("hammer")?,
        nail: p.body_id("nail_link")?,
        nail_qpos: p.joint_qposadr(nail_joint),
        hammer_init: [0.0; 3],
        target: [0.0; 3],
    }))
}

const HANDLE_LENGTH: f64 = 0.14;

impl MwTask for Hammer {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, 0.4, 0.2]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-0.1, 0.4, 0.0], vec![0.1, 0.5, 0.0])
    }

    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        let b = self.box_body;
        p.edit_model(|m| m.body_pos_mut()[b] = [0.24, 0.85, 0.0]);
        self.hammer_init = [rand_vec[0], rand_vec[1], rand_vec[2]];
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // The goal site is read before the hammer moves (no mj_forward in between).
        self.target = p.site_xpos(self.goal_site);
        p.qpos_mut()[9..12].copy_from_slice(&self.hammer_init);
        p.qvel_mut()[9..15].fill(0.0);
        p.forward();
        Ok(())
    }

    fn save(&self) -> Vec<f64> {
        self.target.to_vec()
    }

    fn restore(&mut self, saved: &[f64]) {
        self.target = [saved[0], saved[1], saved[2]];
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        pos.extend_from_slice(&p.xpos(self.hammer));
        pos.extend_from_slice(&p.xpos(self.nail));
        quat.extend_from_slice(&p.xquat(self.hammer));
        quat.extend_from_slice(&p.xquat(self.nail));
    }

    fn evaluate(&self, p: &Physics, obs: &[f64], action: &[f64], base: &Sawyer) -> (f64, bool) {
        let hand = [obs[0], obs[1], obs[2]];
        let hammer = [obs[4], obs[5], obs[6]];
        let head = [hammer[0] + 0.16, hammer[1] + 0.06, hammer[2]];
        let mut threshed = hammer;
        if (hammer[0] - hand[0]).abs() < HANDLE_LENGTH / 2.0 {
            threshed[0] = hand[0];
        }
        let quat_error = norm([obs[7] - 1.0, obs[8], obs[9]]).hypot(obs[10]);
        let reward_quat = (1.0 - quat_error / 0.4).max(0.0);
        let grab = base.caging_reward(
            p,
            action,
            threshed,
            Caging {
                obj_init: self.hammer_init,
                obj_radius: 0.015,
                pad_success_thresh: 0.02,
                xz_thresh: 0.01,
                high_density: true,
            },
        );
        let lifted = f64::from(u8::from(head[2] > 0.02));
        let in_place = 0.1 * lifted + 0.9 * long_tail(norm(sub(self.target, head)), 0.0, 0.02, 0.2);
        let mut reward = (2.0 * grab + 6.0 * in_place) * reward_quat;
        let success = p.qpos()[self.nail_qpos] > 0.09;
        if success && reward > 5.0 {
            reward = 10.0;
        }
        (reward, success)
    }
}
