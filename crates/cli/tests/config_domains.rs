//! Every key `pbrl config keys` lists has a checked domain: set to a value outside it (negative,
//! zero, NaN, huge or of the wrong type, as its domain says), `pbrl train` refuses with an error
//! that names the key, does not panic, and creates no run folder. The table below states each
//! key's out-of-domain values; a key the table lacks fails the test, so a new setting comes
//! with its domain.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

use std::collections::BTreeMap;
use std::process::Command;

/// Out-of-domain values per key, beyond the value of the wrong type every key gets.
const DOMAINS: &[(&str, &[&str])] = &[
    ("algo", &["\"zzz\""]),
    ("backbone", &["\"zzz\""]),
    ("checkpoint_every", &["0", "-1"]),
    ("device", &["\"gpu\""]),
    ("entropy.pool", &["0", "-1"]),
    ("eval.video", &[]),
    ("eval.video_height", &["0", "100000"]),
    ("eval.video_stride", &["0"]),
    ("eval.video_width", &["0", "100000"]),
    ("eval_episodes", &["0"]),
    ("eval_every", &["0"]),
    ("feedback.accuracy_stop", &["0", "-1", "nan", "1e300"]),
    ("feedback.batch", &["0"]),
    ("feedback.candidate_episodes", &["0"]),
    ("feedback.max_feedback", &["0"]),
    ("feedback.method", &["\"zzz\""]),
    ("feedback.query_every", &["0"]),
    ("feedback.reset_updates", &["-1"]),
    ("feedback.reward_epochs", &["0"]),
    ("feedback.segment", &["0"]),
    ("human.bind", &[]),
    ("human.fps", &["0"]),
    ("human.height", &["0"]),
    ("human.instruction", &[]),
    ("human.interface", &["\"zzz\""]),
    ("human.token", &[]),
    ("human.while_waiting", &["\"zzz\""]),
    ("human.width", &["0"]),
    ("knn_k", &["0"]),
    ("knn_norm", &["\"zzz\""]),
    ("log.every", &["0"]),
    ("log.tensorboard", &[]),
    ("plugins", &["[\"zzz\"]"]),
    ("ppe.batch", &["0"]),
    ("ppe.depth", &["0"]),
    ("ppe.epsilon", &["0", "-1", "nan", "1e300"]),
    ("ppe.ext", &[]),
    ("ppe.hidden", &["0"]),
    ("ppe.iterations", &["0"]),
    ("ppe.kappa", &["-1", "2", "nan"]),
    ("ppe.lambda", &["0", "-1", "nan", "1e300"]),
    ("ppe.lr", &["0", "-1", "nan", "2"]),
    ("ppe.mdq", &[]),
    ("ppe.parallel", &[]),
    ("ppe.uniform_actions", &["0"]),
    ("precision", &["\"fp16\""]),
    ("qpa.accuracy_stop", &["0", "-1", "nan", "1e300"]),
    ("qpa.augment", &[]),
    ("qpa.crop_max", &["0"]),
    ("qpa.crop_min", &["0", "1000"]),
    ("qpa.episodes", &["0"]),
    ("qpa.hybrid_replay", &[]),
    ("qpa.omega", &["-1", "2", "nan"]),
    ("qpa.policy_aligned", &[]),
    ("qpa.reward_update", &["0"]),
    ("qpa.tau", &["0"]),
    ("replay_capacity", &["0"]),
    ("reward.batch", &["0"]),
    ("reward.depth", &["0"]),
    ("reward.hidden", &["0", "-1"]),
    ("reward.lr", &["0", "-1", "nan", "1e300"]),
    ("reward.members", &["0", "-1"]),
    ("rune.beta", &["-1", "nan", "1e300"]),
    ("rune.decay", &["-1", "1", "nan"]),
    ("sac.actor_every", &["0"]),
    ("sac.actor_lr", &["0", "-1", "nan", "2"]),
    ("sac.alpha_lr", &["0", "-1", "nan", "2"]),
    ("sac.batch", &["0", "-1"]),
    ("sac.critic_lr", &["0", "-1", "nan", "2"]),
    ("sac.depth", &["0"]),
    ("sac.fused_critic", &[]),
    ("sac.gamma", &["0", "-1", "nan", "2"]),
    ("sac.hidden", &["0", "-1"]),
    ("sac.init_temperature", &["0", "-1", "nan", "1e300"]),
    ("sac.log_std_max", &["nan", "1e300", "-10"]),
    ("sac.log_std_min", &["nan", "-1e300", "10"]),
    ("sac.target_every", &["0"]),
    ("sac.tau", &["0", "-1", "nan", "2"]),
    ("seed", &["-1"]),
    ("seed_steps", &["-1", "1000000000"]),
    ("smoothing.margin", &["-0.1", "0.5", "nan", "1e300"]),
    ("steps", &["0", "-1"]),
    ("surf.crop_max", &["0", "1000"]),
    ("surf.crop_min", &["0", "1000"]),
    ("surf.reward_update", &["0"]),
    ("surf.segment", &["0"]),
    ("surf.threshold", &["0", "0.5", "nan", "2"]),
    ("surf.unlabelled_per_label", &["-1"]),
    ("surf.unlabelled_ratio", &["-1"]),
    ("surf.weight", &["-1", "nan", "1e300"]),
    ("surf.window", &["1000"]),
    ("task", &["\"walker-wlk\""]),
    ("teacher.beta", &["-1", "nan"]),
    ("teacher.eps_equal", &["-1", "2", "nan"]),
    ("teacher.eps_mistake", &["-1", "1.5", "nan"]),
    ("teacher.eps_skip", &["-1", "2", "nan"]),
    ("teacher.gamma", &["0", "-1", "2", "nan"]),
    ("teacher.human", &[]),
    ("threads", &["0"]),
    ("unsup_steps", &["-1"]),
];

fn pbrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pbrl"))
}

/// Every key with its value as `pbrl config keys` prints it for a SURF run.
fn keys() -> BTreeMap<String, String> {
    let out = pbrl()
        .args(["config", "keys", "--task", "walker-walk", "--algo", "surf"])
        .args(["--preset", "cpu-quick"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let (k, rest) = l.split_once(" = ")?;
            let v = rest.split("  #").next().unwrap_or("").trim();
            Some((k.to_string(), v.to_string()))
        })
        .collect()
}

/// A value of another type than `current`'s: a number for a string, a string otherwise.
fn wrong_type(current: &str) -> &'static str {
    if current.starts_with('"') || current == "(unset)" {
        "5"
    } else {
        "\"x\""
    }
}

/// The algorithm and teacher under which a key's section is checked: the method that owns it
/// (its checks apply when it is on), the human teacher for the labelling page's keys.
fn run_for(key: &str) -> (&'static str, &'static str) {
    match key.split('.').next().unwrap_or("") {
        "ppe" => ("ppe", "oracle"),
        "rune" => ("rune", "oracle"),
        "human" => ("pebble", "human"),
        _ => ("surf", "oracle"),
    }
}

#[test]
fn every_key_has_a_domain_and_out_of_it_is_a_named_error() {
    let listed = keys();
    assert!(listed.len() >= 90, "pbrl config keys listed {listed:?}");
    let domains: BTreeMap<&str, &[&str]> = DOMAINS.iter().copied().collect();
    let missing: Vec<&String> = listed
        .keys()
        .filter(|k| !domains.contains_key(k.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "keys without a stated domain in this test: {missing:?}"
    );
    let cases: Vec<(String, String)> = listed
        .iter()
        .flat_map(|(key, current)| {
            let mut values: Vec<&str> = domains[key.as_str()].to_vec();
            values.push(wrong_type(current));
            values
                .into_iter()
                .map(|v| (key.clone(), v.to_string()))
                .collect::<Vec<_>>()
        })
        .collect();
    let checked = cases.len();
    // Four at a time: each is a process start that stops at validation.
    let failures: Vec<String> = std::thread::scope(|scope| {
        let workers: Vec<_> = cases
            .chunks(checked.div_ceil(4))
            .enumerate()
            .map(|(w, chunk)| scope.spawn(move || try_cases(w, chunk)))
            .collect();
        workers
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    assert!(checked > 150, "only {checked} values tried");
    assert!(
        failures.is_empty(),
        "{} of {checked} out-of-domain values:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Runs `pbrl train` with each `key=value` of `cases`; returns what went wrong with each.
fn try_cases(worker: usize, cases: &[(String, String)]) -> Vec<String> {
    let dir = std::env::temp_dir().join(format!("pbrl-domains-{}-{worker}", std::process::id()));
    let mut failures = Vec::new();
    for (key, v) in cases {
        let _ = std::fs::remove_dir_all(&dir);
        let (algo, teacher) = run_for(key);
        let out = pbrl()
            .args(["train", "--task", "walker-walk", "--algo", algo])
            .args(["--teacher", teacher, "--preset", "cpu-quick"])
            .arg(format!("{key}={v}"))
            .arg("--out")
            .arg(&dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let problem = if out.status.success() {
            Some("accepted".to_string())
        } else if err.contains("panicked") || out.status.code() == Some(101) {
            Some(format!("panicked: {err}"))
        } else if !err.contains(key.as_str()) {
            Some(format!("error does not name the key: {err}"))
        } else if dir.exists() {
            Some("left a run folder behind".to_string())
        } else {
            None
        };
        if let Some(p) = problem {
            failures.push(format!("{key}={v}: {p}"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    failures
}
