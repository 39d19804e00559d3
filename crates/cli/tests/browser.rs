//! The labelling page in a real browser: Debian's headless Chromium (`chromium-headless-shell`,
//! installed by `scripts/setup`) is driven over the DevTools protocol through a pipe
//! (`--remote-debugging-pipe`: commands on its fd 3, replies on fd 4, each a JSON text ended by
//! a NUL byte) while a tiny `--teacher human` run waits for labels. The page's clip loads and
//! plays, typing a name and pressing ← records a label that the store holds, and the progress
//! line moves. The test saves a screenshot of the page; with `PBRL_SCREENSHOT=path` it also
//! writes it there (docs/img/labelling-page.png is made that way).

#![allow(clippy::unwrap_used)]

mod common;

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use common::{answer_as_a_person, free_port, human_run};
use serde_json::{Value, json};

const CHROMIUM: &str = "chromium-headless-shell";

struct Browser {
    child: Child,
    profile: std::path::PathBuf,
    to: ChildStdin,
    from: ChildStdout,
    buf: Vec<u8>,
    next_id: u64,
    session: Option<String>,
}

impl Browser {
    fn start() -> Browser {
        // The shell hands Chromium our stdin as its fd 3 and our stdout as its fd 4.
        let profile = std::env::temp_dir().join(format!("pbrl-chromium-{}", std::process::id()));
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "exec {CHROMIUM} --headless --no-sandbox --disable-gpu --remote-debugging-pipe \
                 --window-size=1000,760 --user-data-dir=\"$PROFILE\" about:blank \
                 3<&0 4>&1 1>/dev/null 0</dev/null"
            ))
            .env("PROFILE", &profile)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let to = child.stdin.take().unwrap();
        let from = child.stdout.take().unwrap();
        let mut b = Browser {
            child,
            profile,
            to,
            from,
            buf: Vec::new(),
            next_id: 0,
            session: None,
        };
        let version = b.call("Browser.getVersion", json!({}));
        assert!(
            version["product"].is_string(),
            "{CHROMIUM} did not answer ({version}); scripts/setup installs it"
        );
        b
    }

    /// One DevTools command (on the page's session once attached); its `result`.
    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let mut msg = json!({ "id": self.next_id, "method": method, "params": params });
        if let Some(s) = &self.session {
            msg["sessionId"] = json!(s);
        }
        let mut bytes = serde_json::to_vec(&msg).unwrap();
        bytes.push(0);
        self.to.write_all(&bytes).unwrap();
        self.to.flush().unwrap();
        loop {
            while let Some(end) = self.buf.iter().position(|&c| c == 0) {
                let text: Vec<u8> = self.buf.drain(..=end).collect();
                let reply: Value = serde_json::from_slice(&text[..text.len() - 1]).unwrap();
                if reply["id"] == json!(self.next_id) {
                    assert!(reply.get("error").is_none(), "{method}: {reply}");
                    return reply["result"].clone();
                }
            }
            let mut chunk = [0u8; 65536];
            let n = self.from.read(&mut chunk).unwrap();
            assert!(n > 0, "{CHROMIUM} closed its pipe during {method}");
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }

    fn open(&mut self, url: &str) {
        let target = self.call("Target.createTarget", json!({ "url": url }));
        let attached = self.call(
            "Target.attachToTarget",
            json!({ "targetId": target["targetId"], "flatten": true }),
        );
        self.session = Some(attached["sessionId"].as_str().unwrap().to_string());
    }

    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        );
        r["result"]["value"].clone()
    }

    /// Evaluates `expression` until it is true (or fails after `secs`).
    fn wait_for(&mut self, expression: &str, secs: u64) {
        let t0 = Instant::now();
        while self.eval(expression) != json!(true) {
            assert!(
                t0.elapsed() < Duration::from_secs(secs),
                "the page never got to `{expression}`; its text: {}",
                self.eval("document.body.innerText")
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn key(&mut self, key: &str, code: i64) {
        for kind in ["keyDown", "keyUp"] {
            self.call(
                "Input.dispatchKeyEvent",
                json!({ "type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code }),
            );
        }
    }

    fn screenshot(&mut self) -> Vec<u8> {
        let shot = self.call("Page.captureScreenshot", json!({ "format": "png" }));
        decode_base64(shot["data"].as_str().unwrap())
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        // Closing through the protocol lets Chromium stop its helper processes (a kill leaves
        // them writing to the profile); kill only if it does not exit in time.
        let close = format!(r#"{{"id":{},"method":"Browser.close"}}"#, self.next_id + 1);
        let _ = self.to.write_all(format!("{close}\0").as_bytes());
        let _ = self.to.flush();
        let t0 = Instant::now();
        while self.child.try_wait().ok().flatten().is_none() && t0.elapsed().as_secs() < 10 {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        std::thread::sleep(Duration::from_millis(300));
        let _ = std::fs::remove_dir_all(&self.profile);
    }
}

fn decode_base64(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let digits: Vec<u8> = s.bytes().filter(|&c| c != b'=').map(value).collect();
    digits
        .chunks(4)
        .flat_map(|q| {
            let n = q
                .iter()
                .enumerate()
                .fold(0u32, |acc, (i, &d)| acc | (u32::from(d) << (18 - 6 * i)));
            let bytes = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
            bytes.into_iter().take(q.len() - 1)
        })
        .collect()
}

#[test]
fn a_person_labels_in_headless_chromium() {
    let dir = std::env::temp_dir().join(format!("pbrl-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    // Clips large enough to see the cart move.
    let mut run = human_run(&dir, port, "4", &["human.width=200", "human.height=150"]);
    let mut browser = Browser::start();
    let t0 = Instant::now();
    while common::http(addr, "GET", "/api/state", "").is_none() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no labelling page");
        std::thread::sleep(Duration::from_millis(100));
    }
    browser.open(&format!("http://{addr}/"));

    // The clip loads…
    let clip = "document.getElementById('clip')";
    browser.wait_for(
        &format!("{clip}.complete && {clip}.naturalWidth > 0 && {clip}.src.includes('/api/clip/')"),
        120,
    );
    assert_eq!(
        browser.eval(&format!("{clip}.naturalWidth")),
        json!(2 * 200 + 8),
        "both halves side by side, 8 px apart"
    );
    // …and plays: the page's pixels change while nothing else on it does.
    let mut shots = Vec::new();
    for _ in 0..8 {
        shots.push(browser.screenshot());
        std::thread::sleep(Duration::from_millis(70));
    }
    shots.dedup();
    assert!(shots.len() >= 2, "the clip did not animate");
    let before = browser.eval("document.getElementById('progress').textContent");
    assert!(
        before.as_str().unwrap().starts_with("labelled 0 of"),
        "{before}"
    );

    // A person types a name, then presses ←.
    browser.eval("document.getElementById('annotator').focus()");
    browser.call("Input.insertText", json!({ "text": "browser" }));
    browser.eval("document.activeElement.blur()");
    browser.key("ArrowLeft", 37);
    browser.wait_for(
        "document.getElementById('status').textContent.startsWith('saved: left')",
        30,
    );
    browser.wait_for(
        "document.getElementById('progress').textContent.startsWith('labelled 1 of')",
        10,
    );
    let png = browser.screenshot();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "a PNG screenshot");
    std::fs::write(dir.join("labelling-page.png"), &png).unwrap();
    if let Ok(out) = std::env::var("PBRL_SCREENSHOT") {
        std::fs::write(&out, &png).unwrap();
    }
    drop(browser);

    // The rest of the run is labelled by a script; the browser's label is in the store.
    let (given, _) = answer_as_a_person(&mut run, addr, Duration::ZERO);
    assert_eq!(given, 5);
    assert!(run.wait().unwrap().success());
    let labels = pbrl_human::store::LabelStore::open(&dir.join("labels.sqlite"))
        .unwrap()
        .labels()
        .unwrap();
    assert_eq!(labels.len(), 6);
    let first = &labels[0];
    assert_eq!(
        (first.round, first.pair, first.annotator.as_str()),
        (0, 0, "browser")
    );
    assert_eq!(first.answer, pbrl_human::store::Answer::Left);
    assert!(
        first.latency_ms > 0,
        "latency from the clip loading to the key"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
