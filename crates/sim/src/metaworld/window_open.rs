//! `window-open` (metaworld's `SawyerWindowOpenEnvV3`, reward v2): slide the window 20 cm
//! sideways by its handle; the window's position is the episode's random vector.

use super::{MwTask, Sawyer, hamacher_product, long_tail, norm, sub};
use crate::error::Result;
use crate::physics::Physics;

pub struct WindowOpen {
    window: usize,
    goal_site: usize,
    handle: usize,
    slide_qpos: usize,
    obj_init: [f64; 3],
    target: [f64; 3],
    handle_init: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    let slide = p.joint_id("window_slide")?;
    Ok(Box::new(WindowOpen {
        window: p.body_id("window")?,
        goal_site: p.site_id("goal")?,
        handle: p.site_id("handleOpenStart")?,
        slide_qpos: p.joint_qposadr(slide),
        obj_init: [0.0; 3],
        target: [0.0; 3],
        handle_init: [0.0; 3],
    }))
}

const TARGET_RADIUS: f64 = 0.05;

impl MwTask for WindowOpen {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, f64::from(0.4f32), f64::from(0.2f32)]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-0.1, 0.7, 0.16], vec![0.1, 0.9, 0.16])
    }

    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        self.obj_init = [rand_vec[0], rand_vec[1], rand_vec[2]];
        self.target = [self.obj_init[0] + 0.2, self.obj_init[1], self.obj_init[2]];
        let (window, goal, pos, target) = (self.window, self.goal_site, self.obj_init, self.target);
        p.edit_model(|m| {
            m.body_pos_mut()[window] = pos;
            m.site_pos_mut()[goal] = target;
        });
    }

    fn reset_model(&mut self, p: &mut Physics, _base: &Sawyer) -> Result<()> {
        // The handle's start is read before the window joint is zeroed, with no mj_forward.
        self.handle_init = p.site_xpos(self.handle);
        p.qpos_mut()[self.slide_qpos] = 0.0;
        Ok(())
    }

    fn save(&self) -> Vec<f64> {
        self.handle_init.to_vec()
    }

    fn restore(&mut self, saved: &[f64]) {
        self.handle_init = [saved[0], saved[1], saved[2]];
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        pos.extend_from_slice(&p.site_xpos(self.handle));
        quat.extend_from_slice(&[0.0; 4]);
    }

    fn evaluate(&self, p: &Physics, _obs: &[f64], _action: &[f64], base: &Sawyer) -> (f64, bool) {
        let obj = p.site_xpos(self.handle);
        let tcp = base.tcp_center(p);
        let target_to_obj = (obj[0] - self.target[0]).abs();
        let target_to_obj_init = (self.obj_init[0] - self.target[0]).abs();
        let in_place = long_tail(
            target_to_obj,
            0.0,
            TARGET_RADIUS,
            (target_to_obj_init - TARGET_RADIUS).abs(),
        );
        let handle_radius = 0.02;
        let tcp_to_obj = norm(sub(obj, tcp));
        let tcp_to_obj_init = norm(sub(self.handle_init, base.init_tcp));
        let reach = long_tail(
            tcp_to_obj,
            0.0,
            handle_radius,
            (tcp_to_obj_init - handle_radius).abs(),
        );
        (
            10.0 * hamacher_product(reach, in_place),
            target_to_obj <= TARGET_RADIUS,
        )
    }
}
