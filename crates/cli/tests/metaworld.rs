//! Meta-World in the loop: PPE trains on every Meta-World task from its name (a tiny run each:
//! one 500-step episode of random actions, then PbRL with two rounds of feedback), and the run folders carry
//! B-Pref's success columns: `true_episode_success` (0/1) in train.csv and `success_rate` (a
//! percentage of the evaluation episodes) in eval.csv.

#![allow(clippy::unwrap_used)]

use std::process::Command;

const TINY: [&str; 21] = [
    "--teacher",
    "oracle",
    "--preset",
    "cpu",
    "steps=1500",
    "seed_steps=500",
    "unsup_steps=250",
    "eval_every=1500",
    "eval_episodes=1",
    "sac.hidden=16",
    "sac.batch=16",
    "feedback.query_every=250",
    "feedback.batch=2",
    "feedback.max_feedback=4",
    "feedback.segment=20",
    "feedback.reward_epochs=2",
    "reward.hidden=8",
    "qpa.tau=2",
    "ppe.hidden=8",
    "ppe.iterations=5",
    "qpa.episodes=2",
];

fn column(csv: &str, name: &str) -> Vec<f64> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap_or_else(|| {
        panic!("no column {name} in {header:?}");
    });
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn ppe_runs_on_every_metaworld_task_and_logs_success() {
    let tasks = [
        "door-open",
        "door-unlock",
        "button-press",
        "drawer-open",
        "window-open",
        "sweep-into",
        "hammer",
    ];
    for task in tasks {
        let dir = std::env::temp_dir().join(format!("pbrl-mw-{task}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = Command::new(env!("CARGO_BIN_EXE_pbrl"))
            .args(["train", "--algo", "ppe", "--task", task])
            .args(TINY)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{task}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("success rate"), "{task}: {stdout}");
        let train = std::fs::read_to_string(dir.join("train.csv")).unwrap();
        let success = column(&train, "true_episode_success");
        assert_eq!(success.len(), 3, "{task}: three 500-step episodes\n{train}");
        assert!(success.iter().all(|s| *s == 0.0 || *s == 1.0), "{train}");
        let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        let rate = column(&eval, "success_rate");
        assert!(
            rate.len() == 1 && (rate[0] == 0.0 || rate[0] == 100.0),
            "{task}: one evaluation episode is 0% or 100%\n{eval}"
        );
        let queries = std::fs::read_to_string(dir.join("queries.csv")).unwrap();
        assert!(
            queries.lines().last().unwrap().starts_with("1000,4,"),
            "{task}: two rounds of 2 pairs, at 750 and 1000\n{queries}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
