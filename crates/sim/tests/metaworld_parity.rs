//! Parity with metaworld 3.1.1's own code, in two venvs. For each task the oracle records 300
//! steps of an episode (metaworld's scripted expert mixed with uniform actions, so contacts,
//! grasps and successes occur).
//!
//! - Same engine (`*_matches_metaworld`): metaworld on pbrl's MuJoCo 3.17.0, with the options
//!   and the weld reference pbrl sets to simulate as metaworld's pinned 3.3.0. pbrl must
//!   reproduce the reset observation from the same object/goal vector, and from each recorded
//!   state the step's observation, reward and success, to 1e-5. The oracle also records the
//!   same steps with the free objects (sweep-into's puck, the hammer) lifted 2 cm ("lifted").
//! - Own pin (`*_matches_metaworld_on_its_own_mujoco`): metaworld as pip installs it, on MuJoCo
//!   3.3.0. From every state that engine stepped to, pbrl's observation, reward and success agree
//!   to 1e-5; a single step from a recorded or lifted state agrees to 1e-5 wherever no contact
//!   takes part in it, and every task has such steps. Steps with contacts are counted and their
//!   worst difference printed: MuJoCo 3.17's collision detection differs from 3.3.0's
//!   (docs/metaworld.md).
//!
//! Free rollouts from the reset state with the same actions report how far the engines drift
//! apart over an episode.

#![allow(clippy::unwrap_used)]

mod common;

use common::{close, vec_f64};
use pbrl_sim::metaworld::{MetaWorldEnv, Situation};
use pbrl_sim::{Env, OracleKey};
use serde_json::Value;

const STEPS: usize = 300;
const TOL: f64 = 1e-5;

/// The episode seeds each task is checked on: 0 and 1, or `PBRL_PARITY_SEEDS=2,3,4`.
fn seeds() -> Vec<u64> {
    match std::env::var("PBRL_PARITY_SEEDS") {
        Ok(list) => list
            .split(',')
            .map(|s| {
                s.trim().parse().unwrap_or_else(|_| {
                    panic!("PBRL_PARITY_SEEDS={list}: give seeds as whole numbers, e.g. 2,3,4")
                })
            })
            .collect(),
        Err(_) => vec![0, 1],
    }
}

fn arr3(v: &Value) -> [f64; 3] {
    let x = vec_f64(v);
    [x[0], x[1], x[2]]
}

/// The simulator state `state` (a record, or a record's "after") of oracle output `o`, with the
/// previous frame `prev`.
fn situation(o: &Value, state: &Value, prev: &Value) -> Situation {
    let q = vec_f64(&state["mocap_quat"]);
    Situation {
        rand_vec: vec_f64(&o["rand_vec"]),
        init_tcp: arr3(&o["init_tcp"]),
        time: state["time"].as_f64().unwrap(),
        qpos: vec_f64(&state["qpos"]),
        qvel: vec_f64(&state["qvel"]),
        ctrl: vec_f64(&state["ctrl"]),
        qacc_warmstart: vec_f64(&state["qacc_warmstart"]),
        mocap_pos: arr3(&state["mocap_pos"]),
        mocap_quat: [q[0], q[1], q[2], q[3]],
        prev: vec_f64(prev),
        constants: vec_f64(&o["constants"]),
    }
}

/// The largest |difference| between two observations.
fn worst(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Every number of `got` agrees with `want` to 1e-5 (absolute or relative).
fn assert_obs(task: &str, what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{task}: {what}: observation length");
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        assert!(
            close(*a, *b, TOL),
            "{task}: {what} obs[{i}] = {a}, metaworld {b}"
        );
    }
}

/// The largest |obs difference| of a free rollout of the recorded actions from the reset.
fn rollout_drift(env: &mut MetaWorldEnv, o: &Value) -> f64 {
    env.reset_with(&vec_f64(&o["rand_vec"])).unwrap();
    let mut drift = 0.0f64;
    for r in o["records"].as_array().unwrap() {
        let tr = env.step(&vec_f64(&r["action"])).unwrap();
        drift = drift.max(worst(&tr.observation, &vec_f64(&r["obs"])));
    }
    drift
}

/// The task with the oracle's episode checks: frame skip, episode length, and the reset from
/// the same object/goal vector (its observation difference returned; asserted when `exact`).
fn env_at_reset(task: &str, o: &Value, exact: bool) -> (MetaWorldEnv, f64) {
    let mut env = MetaWorldEnv::new(task).unwrap();
    assert_eq!(
        env.spec().substeps as u64,
        o["frame_skip"].as_u64().unwrap()
    );
    assert_eq!(
        env.spec().episode_length as u64,
        o["max_path_length"].as_u64().unwrap()
    );
    let obs0 = env.reset_with(&vec_f64(&o["rand_vec"])).unwrap();
    let want0 = vec_f64(&o["obs0"]);
    // The reset is itself a rollout (the hand settles for 250 physics steps).
    let reset_drift = worst(&obs0, &want0);
    if exact {
        assert_obs(task, "reset", &obs0, &want0);
        for (a, b) in env.init_tcp().iter().zip(&arr3(&o["init_tcp"])) {
            assert!(close(*a, *b, TOL), "{task}: init_tcp {a}, metaworld {b}");
        }
    }
    (env, reset_drift)
}

/// pbrl's observation `obs` and outcome `got` against record `r`'s observation, reward and
/// success, asserted to 1e-5; returns (|obs difference|, |reward difference|).
fn assert_step(
    task: &str,
    what: &str,
    obs: &[f64],
    got: &pbrl_sim::Revealed,
    r: &Value,
) -> (f64, f64) {
    let want = vec_f64(&r["obs"]);
    assert_obs(task, what, obs, &want);
    let reward = r["reward"].as_f64().unwrap();
    assert!(
        close(got.reward, reward, TOL),
        "{task}: {what} reward {} vs metaworld {reward}",
        got.reward
    );
    let success = r["success"].as_bool().unwrap();
    assert_eq!(got.success, Some(success), "{task}: {what} success");
    (worst(obs, &want), (got.reward - reward).abs())
}

fn parity(task: &str, seed: u64) {
    let o = common::metaworld_oracle(&[task, &seed.to_string(), &STEPS.to_string()]);
    assert_eq!(
        o["mujoco"], "3.17.0",
        "the oracle runs metaworld on pbrl's MuJoCo"
    );
    // On one engine the reset agrees like a single step.
    let (mut env, reset_drift) = env_at_reset(task, &o, true);
    let key = OracleKey::for_teacher_or_evaluator();
    let (mut worst_obs, mut worst_reward, mut successes) = (0.0f64, 0.0f64, 0);
    let lifted = o["lifted"].as_array().unwrap();
    let steps = o["records"].as_array().unwrap().iter().map(|r| ("step", r));
    for (t, (label, r)) in steps
        .chain(lifted.iter().map(|r| ("lifted step", r)))
        .enumerate()
    {
        env.set_situation(&situation(&o, r, &r["prev"])).unwrap();
        let tr = env.step(&vec_f64(&r["action"])).unwrap();
        let got = tr.hidden.reveal(&key);
        let what = format!("{label} {}", t % STEPS);
        let (d_obs, d_reward) = assert_step(task, &what, &tr.observation, &got, r);
        worst_obs = worst_obs.max(d_obs);
        worst_reward = worst_reward.max(d_reward);
        successes += usize::from(got.success == Some(true));
    }
    // Free rollout: how far apart the port and metaworld end up over the recorded episode.
    let drift = rollout_drift(&mut env, &o);
    println!(
        "{task} seed {seed}: {} single steps agree ({} of them lifted; worst |obs diff| {worst_obs:.1e}, worst |reward diff| {worst_reward:.1e}, {successes} successes); reset drift {reset_drift:.1e}, free rollout drift {drift:.1e}",
        STEPS + lifted.len(),
        lifted.len()
    );
}

/// What single steps against metaworld on MuJoCo 3.3.0 gave: the contact-free ones (asserted)
/// and those with a contact (counted).
#[derive(Default)]
struct SingleSteps {
    free: usize,
    free_worst: f64,
    contact: usize,
    contact_over: usize,
    contact_worst: f64,
    flips: usize,
}

impl std::fmt::Display for SingleSteps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.free + self.contact == 0 {
            return write!(f, "none");
        }
        write!(
            f,
            "{} contact-free agree (worst {:.1e}), {} with contacts ({} over 1e-5, worst {:.1e}, {} success flags differ)",
            self.free,
            self.free_worst,
            self.contact,
            self.contact_over,
            self.contact_worst,
            self.flips
        )
    }
}

/// From each of `records` a single step, asserted to 1e-5 where metaworld's MuJoCo found no
/// contact in it, counted where it did.
fn single_steps(
    task: &str,
    env: &mut MetaWorldEnv,
    o: &Value,
    records: &[Value],
    label: &str,
) -> SingleSteps {
    let key = OracleKey::for_teacher_or_evaluator();
    let mut s = SingleSteps::default();
    for (t, r) in records.iter().enumerate() {
        env.set_situation(&situation(o, r, &r["prev"])).unwrap();
        let tr = env.step(&vec_f64(&r["action"])).unwrap();
        let want = vec_f64(&r["obs"]);
        let got = tr.hidden.reveal(&key);
        let diff =
            worst(&tr.observation, &want).max((got.reward - r["reward"].as_f64().unwrap()).abs());
        if r["contact_substeps"].as_u64().unwrap() == 0 {
            let what = format!("contact-free {label} {t}");
            assert_step(task, &what, &tr.observation, &got, r);
            s.free += 1;
            s.free_worst = s.free_worst.max(diff);
        } else {
            s.contact += 1;
            s.contact_over += usize::from(diff > TOL);
            s.contact_worst = s.contact_worst.max(diff);
            s.flips += usize::from(got.success != r["success"].as_bool());
        }
    }
    s
}

/// Against metaworld on its own MuJoCo 3.3.0 (see the module comment).
fn own_pin(task: &str, seed: u64) {
    let o = common::metaworld_pinned_oracle(&[task, &seed.to_string(), &STEPS.to_string()]);
    assert_eq!(
        o["mujoco"], "3.3.0",
        "the pinned venv runs metaworld on the MuJoCo it pins"
    );
    let (mut env, reset_drift) = env_at_reset(task, &o, false);
    let key = OracleKey::for_teacher_or_evaluator();
    let records = o["records"].as_array().unwrap();

    // The task on metaworld's own states: each state its MuJoCo stepped to, with the step's
    // previous frame and action, gives metaworld's observation, reward and success.
    let (mut state_obs, mut state_reward, mut successes) = (0.0f64, 0.0f64, 0);
    for (t, r) in records.iter().enumerate() {
        env.set_situation(&situation(&o, &r["after"], &r["prev"]))
            .unwrap();
        let (obs, hidden) = env.observe_step(&vec_f64(&r["action"]));
        let got = hidden.reveal(&key);
        let what = format!("state after step {t}");
        let (d_obs, d_reward) = assert_step(task, &what, &obs, &got, r);
        state_obs = state_obs.max(d_obs);
        state_reward = state_reward.max(d_reward);
        successes += usize::from(got.success == Some(true));
    }

    // Single steps from each recorded state, and from each with the free objects lifted off
    // the table. Without contacts the two engines take the same step (pbrl forms the mocap
    // weld's reference as 3.3.0 does); with contacts their collision detection differs, which is
    // counted and printed, not asserted.
    let recorded = single_steps(task, &mut env, &o, records, "step");
    let lifted = single_steps(
        task,
        &mut env,
        &o,
        o["lifted"].as_array().unwrap(),
        "lifted step",
    );
    assert!(
        recorded.free + lifted.free > 0,
        "{task} seed {seed}: no single step free of contacts to compare"
    );
    let drift = rollout_drift(&mut env, &o);
    println!(
        "{task} seed {seed} vs MuJoCo 3.3.0: {STEPS} states agree (worst |obs diff| {state_obs:.1e}, |reward diff| {state_reward:.1e}, {successes} successes); single steps: {recorded}; lifted: {lifted}; reset drift {reset_drift:.1e}, free rollout drift {drift:.1e}"
    );
}

#[test]
fn button_press_matches_metaworld() {
    for seed in seeds() {
        parity("button-press", seed);
    }
}

#[test]
fn door_open_matches_metaworld() {
    for seed in seeds() {
        parity("door-open", seed);
    }
}

#[test]
fn door_unlock_matches_metaworld() {
    for seed in seeds() {
        parity("door-unlock", seed);
    }
}

#[test]
fn drawer_open_matches_metaworld() {
    for seed in seeds() {
        parity("drawer-open", seed);
    }
}

#[test]
fn window_open_matches_metaworld() {
    for seed in seeds() {
        parity("window-open", seed);
    }
}

#[test]
fn sweep_into_matches_metaworld() {
    for seed in seeds() {
        parity("sweep-into", seed);
    }
}

#[test]
fn hammer_matches_metaworld() {
    for seed in seeds() {
        parity("hammer", seed);
    }
}

#[test]
fn button_press_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("button-press", seed);
    }
}

#[test]
fn door_open_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("door-open", seed);
    }
}

#[test]
fn door_unlock_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("door-unlock", seed);
    }
}

#[test]
fn drawer_open_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("drawer-open", seed);
    }
}

#[test]
fn window_open_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("window-open", seed);
    }
}

#[test]
fn sweep_into_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("sweep-into", seed);
    }
}

#[test]
fn hammer_matches_metaworld_on_its_own_mujoco() {
    for seed in seeds() {
        own_pin("hammer", seed);
    }
}
