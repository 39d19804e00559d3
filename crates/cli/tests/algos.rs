//! Every algorithm `pbrl algos` lists trains from its name alone: a tiny cartpole run of each
//! finishes, asks for feedback, and logs what its parts log (PPE's `ppe_*` columns, nothing
//! for the others). `pbrl algos` prints one line per algorithm.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

use std::process::Command;

fn pbrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pbrl"))
}

const TINY: [&str; 22] = [
    "--task",
    "cartpole-swingup",
    "--teacher",
    "oracle",
    "--preset",
    "cpu",
    "steps=2100",
    "seed_steps=1000",
    "unsup_steps=200",
    "eval_every=1050",
    "eval_episodes=1",
    "sac.hidden=16",
    "sac.batch=16",
    "feedback.query_every=400",
    "feedback.batch=2",
    "feedback.max_feedback=6",
    "feedback.candidate_episodes=2",
    "feedback.reward_epochs=2",
    "reward.hidden=8",
    "qpa.tau=2",
    "ppe.hidden=8",
    "ppe.iterations=5",
];

#[test]
fn every_listed_algorithm_runs_from_its_name() {
    let out = pbrl().arg("algos").output().unwrap();
    let listing = String::from_utf8_lossy(&out.stdout).to_string();
    let names = [
        "sac",
        "pebble",
        "qpa",
        "ppe",
        "pebble+ppe",
        "surf",
        "rune",
        "pebble+rune",
        "qpa+rune",
    ];
    for n in names {
        assert!(
            listing
                .lines()
                .any(|l| l.split_whitespace().next() == Some(n)),
            "`pbrl algos` has no line for {n}:\n{listing}"
        );
    }
    for algo in names.iter().filter(|n| **n != "sac") {
        let dir = std::env::temp_dir().join(format!(
            "pbrl-algos-{}-{}",
            algo.replace('+', "-"),
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let mut args: Vec<&str> = TINY.to_vec();
        if !algo.contains("surf") {
            args.push("feedback.segment=20"); // SURF keeps its 60-step segments
        }
        let out = pbrl()
            .arg("train")
            .args(["--algo", algo])
            .args(&args)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{algo}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        let queries = std::fs::read_to_string(dir.join("queries.csv")).unwrap();
        let rows: Vec<&str> = queries.lines().skip(1).collect();
        assert_eq!(rows.len(), 3, "{algo}: 3 queries of 2 pairs:\n{queries}");
        let last: Vec<&str> = rows[2].split(',').collect();
        assert_eq!(last[1], "6", "{algo}: all 6 pairs asked");
        let steps: Vec<u64> = rows
            .iter()
            .map(|r| {
                r.split(',')
                    .nth(16)
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0)
            })
            .collect();
        assert!(
            steps.iter().all(|&s| s > 0),
            "{algo}: every round logs the reward model's minibatch steps: {rows:?}"
        );
        let ppe_logged = !last[14].is_empty();
        assert_eq!(
            ppe_logged,
            algo.contains("ppe"),
            "{algo}: ppe columns {rows:?}"
        );
        let backbone = if algo.starts_with("qpa") || *algo == "ppe" {
            "qpa"
        } else {
            "pebble"
        };
        assert!(
            config.contains(&format!("backbone = \"{backbone}\"")),
            "{algo}:\n{config}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A tiny run of four query rounds (segments of 20, 8 labels over 2900 steps) with `extra`
/// arguments, in a temporary folder removed afterwards: its queries, eval and train logs, and its
/// config.toml.
fn four_rounds(test: &str, name: &str, extra: &[&str]) -> (Vec<String>, String) {
    let dir = std::env::temp_dir().join(format!("pbrl-{test}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = pbrl()
        .arg("train")
        .args(TINY)
        .args([
            "feedback.segment=20",
            "steps=2900",
            "feedback.max_feedback=8",
        ])
        .args(extra)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let logs: Vec<String> = ["queries.csv", "eval.csv", "train.csv"]
        .iter()
        .map(|f| std::fs::read_to_string(dir.join(f)).unwrap())
        .collect();
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (logs, config)
}

/// The worked example of docs/extending.md: B-Pref's entropy query as a plugin with a setting
/// (`methods/entropy/`) asks exactly the pairs the built-in selector `feedback.method =
/// "entropy"` asks, so the two runs write the same logs; its `entropy.pool` changes what it
/// asks; and it differs from PEBBLE's default disagreement selector, so the comparison can fail.
#[test]
fn entropy_plugin_asks_what_the_entropy_selector_asks() {
    let run = |name: &str, extra: &[&str]| four_rounds("entropy", name, extra);
    let (plugin, config) = run("plugin", &["--algo", "pebble+entropy"]);
    assert!(config.contains("\"entropy\""), "{config}");
    let (selector, _) = run(
        "selector",
        &["--algo", "pebble", "feedback.method=\"entropy\""],
    );
    assert_eq!(
        plugin, selector,
        "the plugin and the selector ask different pairs"
    );
    assert_eq!(plugin[0].lines().count(), 5, "4 rounds:\n{}", plugin[0]);
    // Its setting, from its own section: a pool of one pair per pair asked asks other rounds.
    assert!(config.contains("[entropy]\npool = 10\n"), "{config}");
    let (small_pool, config) = run("pool", &["--algo", "pebble+entropy", "entropy.pool=1"]);
    assert!(config.contains("[entropy]\npool = 1\n"), "{config}");
    assert_ne!(
        plugin[0], small_pool[0],
        "entropy.pool=1 asked what the pool of 10 asked"
    );
    let (disagreement, _) = run("disagreement", &["--algo", "pebble"]);
    assert_ne!(
        plugin[0], disagreement[0],
        "entropy and disagreement queries gave the same rounds: the test cannot tell them apart"
    );
}

/// The worked example of docs/extending.md of a plugin with its own reward-training step:
/// B-Pref's label smoothing (`methods/smoothing/`) trains r̂ instead of the backbone. At
/// `smoothing.margin = 0` its step is PEBBLE's, so the run writes PEBBLE's logs byte for byte;
/// at its default margin (0.1) r̂ learns other rewards, so the logs differ and the comparison
/// can fail. On QPA it replaces QPA's augmented steps by the epochs.
#[test]
fn smoothing_plugin_trains_the_reward_model_itself() {
    let run = |name: &str, extra: &[&str]| four_rounds("smooth", name, extra);
    let (hard, config) = run(
        "zero",
        &["--algo", "pebble+smoothing", "smoothing.margin=0"],
    );
    assert!(config.contains("[smoothing]\nmargin = 0.0\n"), "{config}");
    let (pebble, _) = run("pebble", &["--algo", "pebble"]);
    assert_eq!(
        hard, pebble,
        "label smoothing at margin 0 trained r̂ otherwise than PEBBLE"
    );
    assert_eq!(hard[0].lines().count(), 5, "4 rounds:\n{}", hard[0]);
    let (smoothed, config) = run("default", &["--algo", "pebble+smoothing"]);
    assert!(config.contains("[smoothing]\nmargin = 0.1\n"), "{config}");
    assert_ne!(
        smoothed[0], pebble[0],
        "smoothed targets (margin 0.1) left r̂'s rounds as PEBBLE's"
    );
    let (on_qpa, _) = run("qpa", &["--algo", "qpa+smoothing", "smoothing.margin=0"]);
    let (qpa, _) = run("qpa-alone", &["--algo", "qpa"]);
    assert_ne!(
        on_qpa[0], qpa[0],
        "on QPA the plugin's epochs gave QPA's augmented training"
    );
}

/// QPA's updates right after the critic reset sample D uniformly, as its `update_after_reset`
/// does; hybrid replay starts with the next step. The first query is at step 1200 here, when D
/// holds 1200 transitions and QPA's window the last 1000, so hybrid minibatches would differ
/// from uniform ones. The evaluation at step 1201 sees the policy right after the reset's
/// updates: with hybrid replay on or off it must be the same, and the one at 2402, after
/// hybrid updates, must not (else the test could not tell the two apart).
#[test]
fn qpa_updates_after_the_critic_reset_sample_uniformly() {
    let run = |name: &str, extra: &[&str]| {
        let dir = std::env::temp_dir().join(format!("pbrl-reset-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = pbrl()
            .arg("train")
            .args(TINY)
            .args([
                "--algo",
                "qpa",
                "feedback.segment=20",
                "eval_every=1201",
                "steps=2402",
            ])
            .args(extra)
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let eval = std::fs::read_to_string(dir.join("eval.csv")).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        eval.lines().skip(1).map(String::from).collect::<Vec<_>>()
    };
    let (hybrid, uniform) = (
        run("hybrid", &[]),
        run("uniform", &["qpa.hybrid_replay=false"]),
    );
    assert_eq!(hybrid.len(), 2, "evaluations at 1201 and 2402: {hybrid:?}");
    assert_eq!(
        hybrid[0], uniform[0],
        "right after the critic reset, hybrid replay on and off must have trained the same"
    );
    assert_ne!(
        hybrid[1], uniform[1],
        "hybrid replay changed nothing by step 2402: the test cannot tell the two apart"
    );
}
