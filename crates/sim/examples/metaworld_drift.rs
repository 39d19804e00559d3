//! How far pbrl's Meta-World steps are from a metaworld oracle recording made on another MuJoCo
//! version (metaworld's pinned 3.3.0): replays every recorded single step and prints the worst
//! observation and reward differences and the number of success flags that disagree. The parity
//! test (`tests/metaworld_parity.rs`) asserts agreement on pbrl's own MuJoCo; this measures the
//! engine gap it leaves out.
//!
//! ```sh
//! python3 -m venv /tmp/mw333 && /tmp/mw333/bin/pip install metaworld==3.1.1 packaging
//! /tmp/mw333/bin/python crates/sim/tests/oracle/metaworld_oracle.py door-open 0 300 > /tmp/door.json
//! cargo run -p pbrl-sim --example metaworld_drift -- door-open /tmp/door.json
//! ```

use pbrl_sim::metaworld::{MetaWorldEnv, Situation};
use pbrl_sim::{Env, OracleKey};
use serde_json::Value;

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

fn arr<const N: usize>(v: &Value) -> [f64; N] {
    let x = nums(v);
    std::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, task, file] = args.as_slice() else {
        return Err("usage: metaworld_drift TASK ORACLE.json".into());
    };
    let o: Value = serde_json::from_str(&std::fs::read_to_string(file)?)?;
    let mut env = MetaWorldEnv::new(task)?;
    let rand_vec = nums(&o["rand_vec"]);
    let key = OracleKey::for_teacher_or_evaluator();
    let (mut worst_obs, mut worst_reward, mut flips, mut over) = (0.0f64, 0.0f64, 0, 0);
    let records = o["records"].as_array().ok_or("no records")?;
    for r in records {
        env.set_situation(&Situation {
            rand_vec: rand_vec.clone(),
            init_tcp: arr(&o["init_tcp"]),
            time: r["time"].as_f64().unwrap_or(0.0),
            qpos: nums(&r["qpos"]),
            qvel: nums(&r["qvel"]),
            ctrl: nums(&r["ctrl"]),
            qacc_warmstart: nums(&r["qacc_warmstart"]),
            mocap_pos: arr(&r["mocap_pos"]),
            mocap_quat: arr(&r["mocap_quat"]),
            prev: nums(&r["prev"]),
        })?;
        let tr = env.step(&nums(&r["action"]))?;
        let d = tr
            .observation
            .iter()
            .zip(nums(&r["obs"]))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let got = tr.hidden.reveal(&key);
        let dr = (got.reward - r["reward"].as_f64().unwrap_or(f64::NAN)).abs();
        worst_obs = worst_obs.max(d);
        worst_reward = worst_reward.max(dr);
        over += usize::from(d > 1e-5 || dr > 1e-5);
        flips += usize::from(got.success != r["success"].as_bool());
    }
    println!(
        "{task}: oracle on MuJoCo {}, {} single steps: worst |obs diff| {worst_obs:.1e}, worst |reward diff| {worst_reward:.1e}, {over} steps over 1e-5, {flips} success flags differ",
        o["mujoco"],
        records.len()
    );
    Ok(())
}
