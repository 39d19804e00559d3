//! Parity with dm_control 1.0.50: for every DMC task, pbrl and dm_control start from the same
//! physics state (dm_control's own reset, copied over as mjSTATE_INTEGRATION), take the same 1000
//! random actions, and must agree on every observation and reward to 1e-6 (absolute or
//! relative) at every step. dm_control runs in the setup venv.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

mod common;

use common::{close, oracle, vec_f64};
use pbrl_sim::dmc::DmcEnv;
use pbrl_sim::{Env, OracleKey};

const STEPS: usize = 1000;
const TOL: f64 = 1e-6;

fn parity(task: &str, seed: u64) {
    let o = oracle(
        "dmc_oracle.py",
        &[task, &seed.to_string(), &STEPS.to_string()],
    );
    assert_eq!(o["mujoco"], "3.17.0", "the oracle must run the same MuJoCo");
    let mut env = DmcEnv::new(task).expect("task builds");
    assert_eq!(
        env.spec().episode_length as f64,
        o["step_limit"].as_f64().unwrap(),
        "episode length"
    );
    assert_eq!(
        env.spec().substeps as u64,
        o["n_sub_steps"].as_u64().unwrap(),
        "substeps"
    );

    let obs0 = env
        .set_physics_state(&vec_f64(&o["state"]))
        .expect("state fits");
    let want0 = vec_f64(&o["obs0"]);
    assert_eq!(obs0.len(), want0.len(), "{task}: observation size");
    assert_eq!(env.spec().observation_dim, want0.len());
    for (i, (a, b)) in obs0.iter().zip(&want0).enumerate() {
        assert!(
            close(*a, *b, TOL),
            "{task}: initial obs[{i}] = {a}, dm_control {b}"
        );
    }

    let key = OracleKey::for_teacher_or_evaluator();
    let actions = o["actions"].as_array().unwrap();
    let mut worst = 0.0f64;
    for (t, a) in actions.iter().enumerate() {
        let tr = env
            .step(&vec_f64(a))
            .unwrap_or_else(|e| panic!("{task}: step {t}: {e}"));
        let want = vec_f64(&o["obs"][t]);
        if std::env::var("PARITY_TRACE").is_ok() {
            let m = tr
                .observation
                .iter()
                .zip(&want)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            eprintln!("{t} {m:e}");
        }
        for (i, (x, y)) in tr.observation.iter().zip(&want).enumerate() {
            worst = worst.max((x - y).abs() / y.abs().max(1.0));
            assert!(
                close(*x, *y, TOL),
                "{task}: step {t}: obs[{i}] = {x}, dm_control {y}"
            );
        }
        let r = tr.hidden.reveal(&key).reward;
        let want_r = o["rewards"][t].as_f64().unwrap();
        assert!(
            close(r, want_r, TOL),
            "{task}: step {t}: reward {r}, dm_control {want_r}"
        );
        assert_eq!(
            tr.done,
            o["last"][t].as_bool().unwrap(),
            "{task}: step {t}: done flag"
        );
    }
    eprintln!("{task}: {STEPS} steps agree; worst scaled difference {worst:.2e}");
}

#[test]
fn walker_stand() {
    parity("walker-stand", 1);
}
#[test]
fn walker_walk() {
    parity("walker-walk", 2);
}
#[test]
fn walker_run() {
    parity("walker-run", 3);
}
#[test]
fn cheetah_run() {
    parity("cheetah-run", 4);
}
#[test]
fn quadruped_walk() {
    parity("quadruped-walk", 5);
}
#[test]
fn quadruped_run() {
    parity("quadruped-run", 6);
}
#[test]
fn humanoid_stand() {
    parity("humanoid-stand", 7);
}
#[test]
fn cartpole_swingup() {
    parity("cartpole-swingup", 8);
}
