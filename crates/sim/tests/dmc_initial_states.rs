//! Initial states follow dm_control's rules. pbrl draws its own random numbers (a portable
//! ChaCha stream, not numpy's), so the test compares distributions: over 60 seeds on each side,
//! every observation component's mean must agree within 4.5 standard errors and its spread
//! within a factor, and the task-specific invariants (ranges, no contact) must hold exactly.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

mod common;

use common::{oracle, vec_f64};
use pbrl_sim::Env;
use pbrl_sim::dmc::DmcEnv;

const N: usize = 60;

fn moments(rows: &[Vec<f64>], i: usize) -> (f64, f64) {
    let n = rows.len() as f64;
    let mean = rows.iter().map(|r| r[i]).sum::<f64>() / n;
    let var = rows.iter().map(|r| (r[i] - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var)
}

fn same_distribution(task: &str) -> DmcEnv {
    let o = oracle("dmc_resets.py", &[task, &N.to_string()]);
    let theirs: Vec<Vec<f64>> = o["obs"].as_array().unwrap().iter().map(vec_f64).collect();
    let mut env = DmcEnv::new(task).unwrap();
    let ours: Vec<Vec<f64>> = (0..N as u64)
        .map(|s| env.reset(1000 + s).unwrap())
        .collect();
    assert_eq!(ours[0].len(), theirs[0].len());
    for i in 0..ours[0].len() {
        let (m1, v1) = moments(&ours, i);
        let (m2, v2) = moments(&theirs, i);
        let se = ((v1 + v2) / N as f64).sqrt();
        assert!(
            (m1 - m2).abs() <= 4.5 * se + 1e-9,
            "{task}: initial obs[{i}] mean {m1:.5} vs dm_control {m2:.5} (se {se:.2e})"
        );
        let (s1, s2) = (v1.sqrt(), v2.sqrt());
        if s1.max(s2) > 1e-9 {
            assert!(
                s1 < 2.0 * s2 + 1e-6 && s2 < 2.0 * s1 + 1e-6,
                "{task}: initial obs[{i}] spread {s1:.5} vs dm_control {s2:.5}"
            );
        }
    }
    env
}

#[test]
fn walker_joints_uniform_in_range() {
    let mut env = same_distribution("walker-walk");
    for seed in 0..20 {
        env.reset(seed).unwrap();
        let p = env.physics();
        for j in 0..p.njnt() {
            if p.model().jnt_limited()[j] {
                let [lo, hi] = p.model().jnt_range()[j];
                let q = p.qpos()[p.joint_qposadr(j)];
                assert!(
                    (lo..=hi).contains(&q),
                    "joint {j} at {q} outside [{lo}, {hi}]"
                );
            }
        }
    }
}

#[test]
fn cheetah_settled_at_time_zero() {
    let mut env = same_distribution("cheetah-run");
    env.reset(3).unwrap();
    assert_eq!(env.physics().time(), 0.0);
}

#[test]
fn quadruped_starts_free_of_contact_at_origin() {
    let mut env = same_distribution("quadruped-walk");
    for seed in 0..10 {
        env.reset(seed).unwrap();
        let p = env.physics();
        assert_eq!(p.ncon(), 0);
        let q = &p.qpos()[..7];
        assert_eq!((q[0], q[1]), (0.0, 0.0));
        let norm: f64 = q[3..7].iter().map(|x| x * x).sum();
        assert!((norm - 1.0).abs() < 1e-12);
    }
}

#[test]
fn humanoid_starts_without_penetration() {
    let mut env = same_distribution("humanoid-stand");
    for seed in 0..10 {
        env.reset(seed).unwrap();
        assert_eq!(env.physics().ncon(), 0);
    }
}

#[test]
fn cartpole_pole_hangs_down() {
    let mut env = same_distribution("cartpole-swingup");
    env.reset(0).unwrap();
    let hinge = env.physics().qpos()[1];
    assert!(
        (hinge - std::f64::consts::PI).abs() < 0.06,
        "pole at {hinge}"
    );
}
