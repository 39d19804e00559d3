//! dm_control/suite/quadruped.py: the four-legged ant-like walker (walk, run).
//!
//! The model is the one `quadruped.make_model(floor_size=20·speed)` builds, not the raw XML: the
//! floor resized, walls, ball, target, terrain height field geom and rangefinders removed.
//! Initial state: a uniformly random orientation (normalised Gaussian quaternion) at x = y = 0,
//! raised from z = 0 in 1 cm steps (each a full reset) until nothing touches. Control timestep
//! 0.02 s = 4 physics steps of 0.005 s.

use mujoco_rs::mujoco_c::mjtSensor;

use super::rewards::{Sigmoid, Tolerance};
use super::{DmcTask, TaskDef, randomizers};
use crate::error::{Result, SimError};
use crate::physics::{JointKind, Physics};
use crate::rng::SimRng;
use crate::xml;

const TIME_LIMIT: f64 = 20.0;
const WALK_SPEED: f64 = 0.5;
const RUN_SPEED: f64 = 5.0;
const MAX_HEIGHT_ATTEMPTS: usize = 10_000;

pub(crate) fn tasks() -> Vec<TaskDef> {
    vec![
        TaskDef {
            edit_xml: |x, t| make_model(x, t, TIME_LIMIT * WALK_SPEED),
            ..super::def(
                "quadruped-walk",
                "quadruped.xml",
                |p| Move::boxed(p, WALK_SPEED),
                0.02,
                4,
            )
        },
        TaskDef {
            edit_xml: |x, t| make_model(x, t, TIME_LIMIT * RUN_SPEED),
            ..super::def(
                "quadruped-run",
                "quadruped.xml",
                |p| Move::boxed(p, RUN_SPEED),
                0.02,
                4,
            )
        },
    ]
}

/// `make_model(floor_size, terrain=False, rangefinders=False, walls_and_ball=False)`.
fn make_model(xml: &str, task: &str, floor_size: f64) -> Result<String> {
    // Python formats the float: f'{10.0} {10.0} .5'.
    let size = format!("{floor_size:?} {floor_size:?} .5");
    let mut x = xml::set_attr(xml, task, "geom", "floor", "size", &size)?;
    for wall in ["wall_px", "wall_py", "wall_nx", "wall_ny"] {
        x = xml::remove_named(&x, task, "geom", wall)?;
    }
    x = xml::remove_named(&x, task, "body", "ball")?;
    x = xml::remove_named(&x, task, "site", "target")?;
    x = xml::remove_named(&x, task, "geom", "terrain")?;
    Ok(xml::remove_all_empty(&x, "rangefinder"))
}

struct Move {
    desired_speed: f64,
    torso: usize,
    root_qpos: usize,
    /// qpos and qvel addresses of the hinge joints, in joint order.
    hinges: Vec<(usize, usize)>,
    velocimeter: usize,
    /// sensordata ranges of the gyro + accelerometer sensors, then of the force + torque ones.
    imu: Vec<(usize, usize)>,
    force_torque: Vec<(usize, usize)>,
}

impl Move {
    fn boxed(p: &Physics, desired_speed: f64) -> Result<Box<dyn DmcTask>> {
        let hinges = (0..p.njnt())
            .filter(|&j| p.joint_kind(j) == JointKind::Hinge)
            .map(|j| (p.joint_qposadr(j), p.joint_dofadr(j)))
            .collect();
        let ranges = |types: &[mjtSensor]| -> Result<Vec<(usize, usize)>> {
            p.sensors_of_type(types)
                .iter()
                .map(|n| p.sensor_range(n))
                .collect()
        };
        Ok(Box::new(Move {
            desired_speed,
            torso: p.body_id("torso")?,
            root_qpos: p.joint_qposadr(p.joint_id("root")?),
            hinges,
            velocimeter: p.sensor_range("velocimeter")?.0,
            imu: ranges(&[mjtSensor::mjSENS_GYRO, mjtSensor::mjSENS_ACCELEROMETER])?,
            force_torque: ranges(&[mjtSensor::mjSENS_FORCE, mjtSensor::mjSENS_TORQUE])?,
        }))
    }

    fn torso_upright(&self, p: &Physics) -> f64 {
        p.xmat(self.torso)[8]
    }
}

impl DmcTask for Move {
    fn initialize_episode(&mut self, physics: &mut Physics, rng: &mut SimRng) -> Result<()> {
        let orientation = randomizers::random_quaternion(rng);
        // _find_non_contacting_height
        let mut z = 0.0;
        for _ in 0..MAX_HEIGHT_ATTEMPTS {
            physics.reset();
            let r = self.root_qpos;
            let q = physics.qpos_mut();
            q[r..r + 3].copy_from_slice(&[0.0, 0.0, z]);
            q[r + 3..r + 7].copy_from_slice(&orientation);
            physics.after_reset();
            if physics.ncon() == 0 {
                return Ok(());
            }
            z += 0.01;
        }
        Err(SimError::NoInitialState {
            task: physics.task().to_string(),
            attempts: MAX_HEIGHT_ATTEMPTS,
        })
    }

    fn observation(&self, p: &Physics, out: &mut Vec<f64>) {
        // egocentric_state: hinge qpos, hinge qvel, act
        out.extend(self.hinges.iter().map(|&(q, _)| p.qpos()[q]));
        out.extend(self.hinges.iter().map(|&(_, v)| p.qvel()[v]));
        out.extend_from_slice(p.act());
        let s = p.sensordata();
        out.extend_from_slice(&s[self.velocimeter..self.velocimeter + 3]);
        out.push(self.torso_upright(p));
        for &(adr, dim) in &self.imu {
            out.extend_from_slice(&s[adr..adr + dim]);
        }
        for &(adr, dim) in &self.force_torque {
            out.extend(s[adr..adr + dim].iter().map(|v| v.asinh()));
        }
    }

    fn reward(&self, p: &Physics) -> f64 {
        let move_reward = Tolerance::bounds(self.desired_speed, f64::INFINITY)
            .margin(self.desired_speed)
            .value_at_margin(0.5)
            .sigmoid(Sigmoid::Linear)
            .eval(p.sensordata()[self.velocimeter]);
        // _upright_reward(deviation_angle=0): deviation = cos(0) = 1.
        let upright = Tolerance::bounds(1.0, f64::INFINITY)
            .sigmoid(Sigmoid::Linear)
            .margin(2.0)
            .value_at_margin(0.0)
            .eval(self.torso_upright(p));
        upright * move_reward
    }
}
