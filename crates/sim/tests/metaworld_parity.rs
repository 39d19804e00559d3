//! Parity with metaworld 3.1.1 (its own code, in its own venv, run on pbrl's MuJoCo 3.17.0 with
//! the options pbrl sets to simulate as metaworld's pinned 3.3.0 defaults): for each task, the
//! oracle records 300 steps of an episode (metaworld's scripted expert mixed with uniform
//! actions, so contacts, grasps and successes occur). pbrl must reproduce the reset observation
//! from the same object/goal vector, and from each recorded state the step's observation, reward
//! and success, to 1e-5. A free rollout from the reset state with the same actions is also run,
//! to report how far the two MuJoCo versions drift apart over an episode.

#![allow(clippy::unwrap_used)]

mod common;

use common::{close, vec_f64};
use pbrl_sim::metaworld::{MetaWorldEnv, Situation};
use pbrl_sim::{Env, OracleKey};
use serde_json::Value;

const STEPS: usize = 300;
const TOL: f64 = 1e-5;

fn arr3(v: &Value) -> [f64; 3] {
    let x = vec_f64(v);
    [x[0], x[1], x[2]]
}

fn parity(task: &str, seed: u64) {
    let o = common::metaworld_oracle(&[task, &seed.to_string(), &STEPS.to_string()]);
    assert_eq!(
        o["mujoco"], "3.17.0",
        "the oracle runs metaworld on pbrl's MuJoCo"
    );
    let mut env = MetaWorldEnv::new(task).unwrap();
    assert_eq!(
        env.spec().substeps as u64,
        o["frame_skip"].as_u64().unwrap()
    );
    assert_eq!(
        env.spec().episode_length as u64,
        o["max_path_length"].as_u64().unwrap()
    );
    let rand_vec = vec_f64(&o["rand_vec"]);
    let obs0 = env.reset_with(&rand_vec).unwrap();
    let want0 = vec_f64(&o["obs0"]);
    assert_eq!(obs0.len(), want0.len());
    // The reset is itself a rollout (the hand settles for 250 physics steps); on one engine it
    // agrees like a single step.
    let reset_drift = obs0
        .iter()
        .zip(&want0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    for (i, (a, b)) in obs0.iter().zip(&want0).enumerate() {
        assert!(
            close(*a, *b, TOL),
            "{task}: reset obs[{i}] = {a}, metaworld {b}"
        );
    }
    let init_tcp = arr3(&o["init_tcp"]);
    for (a, b) in env.init_tcp().iter().zip(&init_tcp) {
        assert!(close(*a, *b, TOL), "{task}: init_tcp {a}, metaworld {b}");
    }

    let key = OracleKey::for_teacher_or_evaluator();
    let records = o["records"].as_array().unwrap();
    let (mut worst_obs, mut worst_reward, mut successes) = (0.0f64, 0.0f64, 0);
    for (t, r) in records.iter().enumerate() {
        let q = vec_f64(&r["mocap_quat"]);
        env.set_situation(&Situation {
            rand_vec: rand_vec.clone(),
            init_tcp,
            time: r["time"].as_f64().unwrap(),
            qpos: vec_f64(&r["qpos"]),
            qvel: vec_f64(&r["qvel"]),
            ctrl: vec_f64(&r["ctrl"]),
            qacc_warmstart: vec_f64(&r["qacc_warmstart"]),
            mocap_pos: arr3(&r["mocap_pos"]),
            mocap_quat: [q[0], q[1], q[2], q[3]],
            prev: vec_f64(&r["prev"]),
        })
        .unwrap();
        let tr = env.step(&vec_f64(&r["action"])).unwrap();
        let want = vec_f64(&r["obs"]);
        for (i, (a, b)) in tr.observation.iter().zip(&want).enumerate() {
            worst_obs = worst_obs.max((a - b).abs());
            assert!(
                close(*a, *b, TOL),
                "{task}: step {t} obs[{i}] = {a}, metaworld {b}"
            );
        }
        let got = tr.hidden.reveal(&key);
        if std::env::var("PARITY_TRACE").is_ok() && t < 2 {
            println!(
                "{task} step {t} ours {:?}\n theirs {:?}",
                tr.observation, want
            );
        }
        let reward = r["reward"].as_f64().unwrap();
        worst_reward = worst_reward.max((got.reward - reward).abs());
        assert!(
            close(got.reward, reward, TOL),
            "{task}: step {t} reward {} vs metaworld {reward}",
            got.reward
        );
        let success = r["success"].as_bool().unwrap();
        assert_eq!(got.success, Some(success), "{task}: step {t} success");
        successes += usize::from(success);
    }

    // Free rollout: how far apart the two MuJoCo versions end up over the recorded episode.
    env.reset_with(&rand_vec).unwrap();
    let mut drift = 0.0f64;
    for r in records {
        let tr = env.step(&vec_f64(&r["action"])).unwrap();
        for (a, b) in tr.observation.iter().zip(vec_f64(&r["obs"])) {
            drift = drift.max((a - b).abs());
        }
    }
    println!(
        "{task} seed {seed}: {STEPS} single steps agree (worst |obs diff| {worst_obs:.1e}, worst |reward diff| {worst_reward:.1e}, {successes} successes); reset drift {reset_drift:.1e}, free rollout drift {drift:.1e}"
    );
}

#[test]
fn button_press_matches_metaworld() {
    parity("button-press", 0);
    parity("button-press", 1);
}

#[test]
fn door_open_matches_metaworld() {
    parity("door-open", 0);
    parity("door-open", 1);
}

#[test]
fn door_unlock_matches_metaworld() {
    parity("door-unlock", 0);
    parity("door-unlock", 1);
}

#[test]
fn drawer_open_matches_metaworld() {
    parity("drawer-open", 0);
    parity("drawer-open", 1);
}

#[test]
fn window_open_matches_metaworld() {
    parity("window-open", 0);
    parity("window-open", 1);
}

#[test]
fn sweep_into_matches_metaworld() {
    parity("sweep-into", 0);
    parity("sweep-into", 1);
}

#[test]
fn hammer_matches_metaworld() {
    parity("hammer", 0);
    parity("hammer", 1);
}
