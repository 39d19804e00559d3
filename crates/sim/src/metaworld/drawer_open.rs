//! `drawer-open` (metaworld's `SawyerDrawerOpenEnvV3`, reward v2): pull the drawer out 20 cm by
//! its handle; the drawer's position is the episode's random vector.

use super::{MwTask, Sawyer, long_tail, norm};
use crate::error::Result;
use crate::physics::Physics;

pub struct DrawerOpen {
    drawer: usize,
    drawer_link: usize,
    goal_site: usize,
    target: [f64; 3],
}

pub fn make(p: &Physics) -> Result<Box<dyn MwTask>> {
    Ok(Box::new(DrawerOpen {
        drawer: p.body_id("drawer")?,
        drawer_link: p.body_id("drawer_link")?,
        goal_site: p.site_id("goal")?,
        target: [0.0; 3],
    }))
}

const MAX_DIST: f64 = 0.2;

impl MwTask for DrawerOpen {
    fn hand_bounds(&self) -> ([f64; 3], [f64; 3]) {
        ([-0.5, 0.40, 0.05], [0.5, 1.0, 0.5])
    }

    fn hand_init_pos(&self) -> [f64; 3] {
        [0.0, f64::from(0.6f32), f64::from(0.2f32)]
    }

    fn reset_space(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-0.1, 0.9, 0.0], vec![0.1, 0.9, 0.0])
    }

    fn place(&mut self, p: &mut Physics, rand_vec: &[f64]) {
        let pos = [rand_vec[0], rand_vec[1], rand_vec[2]];
        self.target = [pos[0], pos[1] - 0.16 - MAX_DIST, pos[2] + 0.09];
        let (drawer, goal, target) = (self.drawer, self.goal_site, self.target);
        p.edit_model(|m| {
            m.body_pos_mut()[drawer] = pos;
            m.site_pos_mut()[goal] = target;
        });
    }

    fn reset_model(&mut self, _p: &mut Physics, _base: &Sawyer) -> Result<()> {
        Ok(()) // metaworld moves nothing else and does not call mj_forward here
    }

    fn objects(&self, p: &Physics, pos: &mut Vec<f64>, quat: &mut Vec<f64>) {
        let d = p.xpos(self.drawer_link);
        pos.extend_from_slice(&[d[0], d[1] - 0.16, d[2]]);
        quat.extend_from_slice(&p.xquat(self.drawer_link));
    }

    fn evaluate(&self, _p: &Physics, obs: &[f64], _action: &[f64], base: &Sawyer) -> (f64, bool) {
        let gripper = [obs[0], obs[1], obs[2]];
        let handle = [obs[4], obs[5], obs[6]];
        let t = self.target;
        let handle_error = norm([handle[0] - t[0], handle[1] - t[1], handle[2] - t[2]]);
        let opening = long_tail(handle_error, 0.0, 0.02, MAX_DIST);
        let handle_init = [t[0], t[1] + MAX_DIST, t[2]];
        let scale = [3.0, 3.0, 1.0];
        let err = |a: [f64; 3], b: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|i| (a[i] - b[i]) * scale[i])
        };
        let caging = long_tail(
            norm(err(handle, gripper)),
            0.0,
            0.01,
            norm(err(handle_init, base.init_tcp)),
        );
        (5.0 * (caging + opening), handle_error <= 0.03)
    }
}
