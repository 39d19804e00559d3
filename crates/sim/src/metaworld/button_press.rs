//! `button-press` (metaworld's `SawyerButtonPressEnvV3`, reward version v2): push the button on
//! the front of a box in; the box's position is the episode's random vector.

use super::{MwTask, Sawyer, hamacher_product, long_tail, norm, sub};
use crate::error::Result;
use crate::physics::Physics;

pub struct ButtonPress {
    button: usize,
    box_body: usize,
    hole: usize,
    start: usize,
    /// Episode constants: `_target_pos` (the hole site) and the button's initial distance to it.
    target: [f64; 3],
    obj_to_target_init: f64,
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    Ok(Box::new(ButtonPress {
        button: p.body_id("button")?,
        box_body: p.body_id("box")?,
        hole: p.site_id("hole")?,
        start: p.site_id("buttonStart")?,
        target: [0.0; 3],
        obj_to_target_init: 0.0,
    }))
}

impl MwTask for ButtonPress {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        // float32 in metaworld's init_config
        [0.0, f64::from(0.4f32), f64::from(0.2f32)]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-0.1, 0.85, 0.115], vec![0.1, 0.9, 0.115])
    }

    fn place(&mut self, p: &mut Physics, pos: &[f64]) {
        let b = self.box_body;
        p.edit_model(|m| m.body_pos_mut()[b] = [pos[0], pos[1], pos[2]]);
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // _set_obj_xyz(0): the button joint back to 0, at rest.
        let mut state = p.qpos().to_vec();
        state[9] = 0.0;
        p.qpos_mut().copy_from_slice(&state);
        p.qvel_mut()[9] = 0.0;
        p.forward();
        self.target = p.site_xpos(self.hole);
        self.obj_to_target_init = (self.target[1] - p.site_xpos(self.start)[1]).abs();
        Ok(())
    }

    fn restore(&mut self, saved: &[f64]) {
        self.target = [saved[0], saved[1], saved[2]];
        self.obj_to_target_init = saved[3];
    }

    fn save(&self) -> Vec<f64> {
        vec![
            self.target[0],
            self.target[1],
            self.target[2],
            self.obj_to_target_init,
        ]
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        let b = p.xpos(self.button);
        pos.extend_from_slice(&[b[0], b[1] - 0.193, b[2]]);
        quat.extend_from_slice(&p.xquat(self.button));
    }

    fn evaluate(&self, p: &Physics, obs: &[f64], _action: &[f64], base: &Sawyer) -> (f64, bool) {
        let obj = [obs[4], obs[5], obs[6]];
        let tcp = base.tcp_center(p);
        let tcp_to_obj = norm(sub(obj, tcp));
        let tcp_to_obj_init = norm(sub(obj, base.init_tcp));
        let obj_to_target = (self.target[1] - obj[1]).abs();
        let tcp_closed = obs[3].max(0.0);
        let near_button = long_tail(tcp_to_obj, 0.0, 0.05, tcp_to_obj_init);
        let button_pressed = long_tail(obj_to_target, 0.0, 0.005, self.obj_to_target_init);
        let mut reward = 2.0 * hamacher_product(tcp_closed, near_button);
        if tcp_to_obj <= 0.05 {
            reward += 8.0 * button_pressed;
        }
        (reward, obj_to_target <= 0.02)
    }
}
