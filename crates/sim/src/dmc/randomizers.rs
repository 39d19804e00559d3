//! dm_control/suite/utils/randomizers.py.

use std::f64::consts::PI;

use crate::physics::{JointKind, Physics};
use crate::rng::SimRng;

fn normalized(mut q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.iter_mut().for_each(|x| *x /= n);
    q
}

/// A quaternion drawn from a Gaussian and normalised: uniform on the unit 3-sphere.
pub fn random_quaternion(rng: &mut SimRng) -> [f64; 4] {
    normalized([rng.normal(), rng.normal(), rng.normal(), rng.normal()])
}

/// `random_limited_quaternion`: a random axis, an angle uniform in [0, limit).
fn random_limited_quaternion(rng: &mut SimRng, limit: f64) -> [f64; 4] {
    let axis = {
        let a = [rng.normal(), rng.normal(), rng.normal()];
        let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let angle = rng.unit() * limit;
    let (s, c) = (angle / 2.0).sin_cos();
    [c, axis[0] * s, axis[1] * s, axis[2] * s]
}

/// `randomize_limited_and_rotational_joints`:
/// - limited hinges and slides: uniform in their range;
/// - unlimited hinges: uniform in [-π, π];
/// - ball joints: uniform on the 3-sphere, or on a sector of it when limited;
/// - free joints: only the orientation, from a normalised uniform [0, 1)⁴ draw (dm_control's
///   own comment says it should be Gaussian; we keep its behaviour, as the benchmarks do);
///   the position is not randomised.
pub fn randomize_limited_and_rotational_joints(physics: &mut Physics, rng: &mut SimRng) {
    for j in 0..physics.njnt() {
        let kind = physics.joint_kind(j);
        let limited = physics.model().jnt_limited()[j];
        let [lo, hi] = physics.model().jnt_range()[j];
        let adr = physics.joint_qposadr(j);
        let qpos = physics.qpos_mut();
        match (kind, limited) {
            (JointKind::Hinge | JointKind::Slide, true) => qpos[adr] = rng.uniform(lo, hi),
            (JointKind::Ball, true) => {
                qpos[adr..adr + 4].copy_from_slice(&random_limited_quaternion(rng, hi))
            }
            (JointKind::Hinge, false) => qpos[adr] = rng.uniform(-PI, PI),
            (JointKind::Ball, false) => qpos[adr..adr + 4].copy_from_slice(&random_quaternion(rng)),
            (JointKind::Free, false) => {
                let q = normalized([rng.unit(), rng.unit(), rng.unit(), rng.unit()]);
                qpos[adr + 3..adr + 7].copy_from_slice(&q);
            }
            (JointKind::Slide, false) | (JointKind::Free, true) => {}
        }
    }
}
