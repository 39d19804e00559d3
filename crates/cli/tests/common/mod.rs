//! Helpers shared by the integration tests: running pbrl and the setup venv's Python, and
//! talking to the labelling server.

#![allow(dead_code)] // each test binary uses its own part of these helpers

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// (status, body) of one HTTP/1.1 request with a JSON body; `None` if the server is not there.
pub fn http(addr: SocketAddr, method: &str, path: &str, body: &str) -> Option<(u16, String)> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).ok()?;
    let mut out = Vec::new();
    s.read_to_end(&mut out).ok()?;
    let text = String::from_utf8_lossy(&out).to_string();
    let status = text.split_whitespace().nth(1)?.parse().ok()?;
    Some((
        status,
        text.split("\r\n\r\n").nth(1).unwrap_or("").to_string(),
    ))
}

/// A TCP port nothing listens on right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A tiny PEBBLE run on cartpole: 3 queries of 2 pairs (at steps 1200, 1600, 2000), small clips.
pub const TINY: [&str; 16] = [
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
    "feedback.segment=10",
    "feedback.candidate_episodes=2",
    "feedback.reward_epochs=2",
    "reward.hidden=8",
    "human.width=48",
    "human.height=32",
];

/// The "person": answers whatever the page shows next, left, right, equal in turn, each after
/// `think` seconds, until the run exits. Returns the answers given and the last page state.
pub fn answer_as_a_person(
    child: &mut std::process::Child,
    addr: SocketAddr,
    think: Duration,
) -> (usize, String) {
    let t0 = Instant::now();
    let mut given = 0;
    let mut last_state = String::new();
    loop {
        if child.try_wait().unwrap().is_some() {
            return (given, last_state);
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "the run did not finish"
        );
        let Some((200, state)) = http(addr, "GET", "/api/state", "") else {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        };
        let next = next_query(&state);
        last_state = state;
        let Some(id) = next else {
            std::thread::sleep(Duration::from_millis(50));
            continue;
        };
        let (st, clip) = http(addr, "GET", &format!("/api/clip/{id}"), "").unwrap();
        assert_eq!(st, 200, "clip {id}: {clip}");
        assert!(clip.contains("acTL"), "the clip is an animated PNG");
        std::thread::sleep(think);
        post_label(addr, id, ["left", "right", "equal"][given % 3], 700);
        given += 1;
    }
}

/// The `next` query id of a `/api/state` answer (`None` when nothing is pending).
pub fn next_query(state: &str) -> Option<i64> {
    state
        .split("\"next\":")
        .nth(1)
        .and_then(|s| s.split([',', '}']).next())
        .and_then(|s| s.parse::<i64>().ok())
}

/// Posts `answer` to query `id` as annotator "script"; the server must say 200.
pub fn post_label(addr: SocketAddr, id: i64, answer: &str, latency_ms: i64) {
    let body = format!(
        "{{\"query_id\":{id},\"answer\":\"{answer}\",\"annotator\":\"script\",\"latency_ms\":{latency_ms}}}"
    );
    let (st, res) = http(addr, "POST", "/api/label", &body).unwrap();
    assert_eq!(st, 200, "{res}");
}

pub fn human_run(
    dir: &std::path::Path,
    port: u16,
    seed: &str,
    extra: &[&str],
) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_pbrl"))
        .args([
            "train",
            "--task",
            "cartpole-swingup",
            "--algo",
            "pebble",
            "--teacher",
            "human",
        ])
        .args(["--preset", "cpu", "--seed", seed, "--out"])
        .arg(dir)
        .args(TINY)
        .args(extra)
        .arg(format!("human.bind=\"127.0.0.1:{port}\""))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The setup venv's Python: `$PBRL_PYTHON`, else the one it named when the tests were built
/// (scripts/setup writes it into .cargo/config.toml).
pub fn python() -> PathBuf {
    std::env::var_os("PBRL_PYTHON")
        .map(PathBuf::from)
        .or_else(|| option_env!("PBRL_PYTHON").map(PathBuf::from))
        .expect("PBRL_PYTHON is not set: run scripts/setup (it writes .cargo/config.toml)")
}

/// Runs `cmd` to its end; the test fails with its stderr unless it succeeded. Returns stdout.
pub fn output_ok(cmd: &mut Command) -> String {
    let out = cmd.output().expect("cannot start the command");
    assert!(
        out.status.success(),
        "{cmd:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs a Python script of this crate's (or the sim crate's) tests with the setup venv's
/// interpreter and parses the JSON it prints.
pub fn python_json(script: &Path, args: &[&Path]) -> serde_json::Value {
    let out = output_ok(Command::new(python()).arg(script).args(args));
    serde_json::from_str(&out).expect("the script printed no JSON")
}
