//! `door-unlock` (metaworld's `SawyerDoorUnlockEnvV3`, reward v2): push the lock's lever 10 cm
//! sideways; the door's position is the episode's random vector.

use super::{MwTask, Sawyer, long_tail, norm};
use crate::error::Result;
use crate::physics::Physics;

pub struct DoorUnlock {
    door: usize,
    lock_link: usize,
    lock_start: usize,
    door_link: usize,
    target: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    Ok(Box::new(DoorUnlock {
        door: p.body_id("door")?,
        lock_link: p.body_id("lock_link")?,
        lock_start: p.site_id("lockStartUnlock")?,
        door_link: p.body_id("door_link")?,
        target: [0.0; 3],
    }))
}

const LOCK_LENGTH: f64 = 0.1;

impl MwTask for DoorUnlock {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, -0.15], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, f64::from(0.6f32), f64::from(0.2f32)]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-0.1, 0.8, 0.15], vec![0.1, 0.85, 0.15])
    }

    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        let door = self.door;
        let pos = [rand_vec[0], rand_vec[1], rand_vec[2]];
        p.edit_model(|m| m.body_pos_mut()[door] = pos);
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // _set_obj_xyz(1.5708): the lock down, at rest.
        #[allow(clippy::approx_constant)] // metaworld writes 1.5708, not π/2
        let down = 1.5708;
        p.qpos_mut()[9] = down;
        p.qvel_mut()[9] = 0.0;
        p.forward();
        let lock = p.xpos(self.lock_link);
        self.target = [lock[0] + 0.1, lock[1] - 0.04, lock[2]];
        Ok(())
    }

    fn save(&self) -> Vec<f64> {
        self.target.to_vec()
    }

    fn restore(&mut self, saved: &[f64]) {
        self.target = [saved[0], saved[1], saved[2]];
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        pos.extend_from_slice(&p.site_xpos(self.lock_start));
        quat.extend_from_slice(&p.xquat(self.door_link));
    }

    fn evaluate(&self, p: &Physics, obs: &[f64], _action: &[f64], base: &Sawyer) -> (f64, bool) {
        let gripper = [obs[0], obs[1], obs[2]];
        let lock = [obs[4], obs[5], obs[6]];
        let offset = [0.0, 0.055, 0.07];
        let scale = [0.25, 1.0, 0.5];
        // metaworld's obj_init_pos is a view of the lock link's position: the current one.
        let lock_link = p.xpos(self.lock_link);
        let shoulder = |from: [f64; 3], to: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|i| (from[i] + offset[i] - to[i]) * scale[i])
        };
        let to_lock = norm(shoulder(gripper, lock));
        let to_lock_init = norm(shoulder(base.init_tcp, lock_link));
        let ready_to_push = long_tail(to_lock, 0.0, 0.02, to_lock_init);
        let obj_to_target = (self.target[0] - lock[0]).abs();
        let pushed = long_tail(obj_to_target, 0.0, 0.005, LOCK_LENGTH);
        (2.0 * ready_to_push + 8.0 * pushed, obj_to_target <= 0.02)
    }
}
