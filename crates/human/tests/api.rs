//! The labelling server's HTTP API: labelling, undo, idempotent re-posts, bad inputs (unknown
//! query id, bad answer, malformed and oversized bodies) and the token.

#![allow(clippy::unwrap_used)]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;

use pbrl_human::server::{ServerConfig, ServerError, start};
use pbrl_human::store::LabelStore;

/// (status, body) of one HTTP/1.1 request.
fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[&str],
    body: &str,
) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    for h in headers {
        req.push_str(h);
        req.push_str("\r\n");
    }
    if !body.is_empty() || method == "POST" {
        req.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            body.len()
        ));
    }
    req.push_str("\r\n");
    req.push_str(body);
    s.write_all(req.as_bytes()).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    let text = String::from_utf8_lossy(&out).to_string();
    let status = text
        .split_whitespace()
        .nth(1)
        .unwrap_or("0")
        .parse()
        .unwrap_or(0);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("").to_string();
    (status, body)
}

fn setup(
    name: &str,
    token: Option<&str>,
) -> (
    pbrl_human::server::Server,
    Arc<LabelStore>,
    Vec<i64>,
    PathBuf,
) {
    let dir = std::env::temp_dir().join(format!("pbrl-api-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("clips")).unwrap();
    let store = Arc::new(LabelStore::open(&dir.join("labels.sqlite")).unwrap());
    let ids = store.add_round(0, 5000, 3).unwrap();
    std::fs::write(
        dir.join("clips").join(pbrl_human::server::clip_name(0, 0)),
        b"\x89PNG fake",
    )
    .unwrap();
    let server = start(
        ServerConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            token: token.map(String::from),
            task: "cheetah-run".into(),
            instruction: "Which cheetah runs forward faster?".into(),
            budget: 97,
            clips: dir.join("clips"),
            waiting: "paused".into(),
        },
        Arc::clone(&store),
    )
    .unwrap();
    (server, store, ids, dir)
}

#[test]
fn labelling_undo_and_idempotent_reposts() {
    let (server, store, ids, dir) = setup("flow", None);
    let a = server.addr;
    let (st, page) = request(a, "GET", "/", &[], "");
    assert_eq!(st, 200);
    assert!(page.contains("ArrowLeft") && page.contains("/api/label"));
    let (st, state) = request(a, "GET", "/api/state", &[], "");
    assert_eq!(st, 200, "{state}");
    assert!(
        state.contains(&format!("\"next\":{}", ids[0])) && state.contains("\"budget_left\":94"),
        "{state}"
    );
    let (st, clip) = request(a, "GET", &format!("/api/clip/{}", ids[0]), &[], "");
    assert_eq!(st, 200);
    assert!(clip.contains("PNG"));
    let body = format!(
        "{{\"query_id\":{},\"answer\":\"left\",\"annotator\":\"ann\",\"latency_ms\":1200}}",
        ids[0]
    );
    let (st, res) = request(a, "POST", "/api/label", &[], &body);
    assert_eq!(st, 200, "{res}");
    assert!(
        res.contains("\"saved\":true") && res.contains("\"already\":false"),
        "{res}"
    );
    // On disk before the answer: a second connection to the database sees it.
    let other = LabelStore::open(&dir.join("labels.sqlite")).unwrap();
    assert_eq!(other.labels().unwrap().len(), 1);
    assert_eq!(other.labels().unwrap()[0].latency_ms, 1200);
    // The same post again (a retry after a lost answer): saved, nothing duplicated.
    let (st, res) = request(a, "POST", "/api/label", &[], &body);
    assert_eq!(st, 200);
    assert!(res.contains("\"already\":true"), "{res}");
    assert_eq!(store.labels().unwrap().len(), 1);
    // A different answer from someone else conflicts.
    let (st, res) = request(
        a,
        "POST",
        "/api/label",
        &[],
        &format!(
            "{{\"query_id\":{},\"answer\":\"right\",\"annotator\":\"bob\"}}",
            ids[0]
        ),
    );
    assert_eq!(st, 409, "{res}");
    assert!(
        res.contains("already labelled") && res.contains("ann"),
        "{res}"
    );
    // Undo, then the query is pending again and can be answered anew.
    let (st, res) = request(a, "POST", "/api/undo", &[], "{\"annotator\":\"ann\"}");
    assert_eq!(st, 200, "{res}");
    assert!(res.contains(&format!("\"undone\":{}", ids[0])));
    let (st, _) = request(a, "POST", "/api/undo", &[], "{\"annotator\":\"ann\"}");
    assert_eq!(st, 404, "nothing left to undo");
    assert_eq!(store.pending().unwrap(), ids);
    for (id, ans) in ids.iter().zip(["right", "equal", "skip"]) {
        let (st, res) = request(
            a,
            "POST",
            "/api/label",
            &[],
            &format!(
                "{{\"query_id\":{id},\"answer\":\"{ans}\",\"annotator\":\"bob\",\"latency_ms\":5}}"
            ),
        );
        assert_eq!(st, 200, "{res}");
    }
    let (_, state) = request(a, "GET", "/api/state", &[], "");
    assert!(
        state.contains("\"answered\":2")
            && state.contains("\"skipped\":1")
            && state.contains("\"next\":null"),
        "{state}"
    );
    drop(server);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_inputs_are_4xx_with_the_bad_value_named() {
    let (server, store, ids, dir) = setup("bad", None);
    let a = server.addr;
    let cases: Vec<(String, u16, &str)> = vec![
        (
            "{\"query_id\":12345,\"answer\":\"left\",\"annotator\":\"x\"}".into(),
            404,
            "unknown query id 12345",
        ),
        (
            format!(
                "{{\"query_id\":{},\"answer\":\"up\",\"annotator\":\"x\"}}",
                ids[0]
            ),
            422,
            "answer \\\"up\\\"",
        ),
        (
            format!(
                "{{\"query_id\":{},\"answer\":1,\"annotator\":\"x\"}}",
                ids[0]
            ),
            422,
            "answer 1",
        ),
        (
            format!(
                "{{\"query_id\":\"{}\",\"answer\":\"left\",\"annotator\":\"x\"}}",
                ids[0]
            ),
            422,
            "query_id",
        ),
        (
            format!("{{\"query_id\":{},\"answer\":\"left\"}}", ids[0]),
            422,
            "annotator is missing",
        ),
        (
            format!(
                "{{\"query_id\":{},\"answer\":\"left\",\"annotator\":\"\"}}",
                ids[0]
            ),
            422,
            "annotator",
        ),
        (
            format!(
                "{{\"query_id\":{},\"answer\":\"left\",\"annotator\":\"x\",\"latency_ms\":-4}}",
                ids[0]
            ),
            422,
            "latency_ms -4",
        ),
        (
            format!(
                "{{\"query_id\":{},\"answer\":\"left\",\"annotator\":\"x\",\"extra\":1}}",
                ids[0]
            ),
            422,
            "unknown field \\\"extra\\\"",
        ),
        ("{not json".into(), 400, "not JSON"),
        ("[1,2]".into(), 400, "JSON object"),
    ];
    for (body, status, needle) in &cases {
        let (st, res) = request(a, "POST", "/api/label", &[], body);
        assert_eq!(st, *status, "{body} -> {res}");
        assert!(res.contains(needle), "{body} -> {res} (wanted {needle})");
    }
    let big = format!("{{\"annotator\":\"{}\"}}", "x".repeat(10_000));
    let (st, _) = request(a, "POST", "/api/undo", &[], &big);
    assert_eq!(st, 413, "oversized body");
    let (st, res) = request(a, "GET", "/api/clip/abc", &[], "");
    assert_eq!(st, 400, "{res}");
    let (st, res) = request(a, "GET", &format!("/api/clip/{}", ids[1]), &[], "");
    assert_eq!(st, 404, "a query without a clip file: {res}");
    assert!(
        store.labels().unwrap().is_empty(),
        "no bad input stored anything"
    );
    drop(server);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn token_is_required_off_loopback_and_checked_when_set() {
    let store = Arc::new(
        LabelStore::open(
            &std::env::temp_dir().join(format!("pbrl-api-tok-{}.sqlite", std::process::id())),
        )
        .unwrap(),
    );
    let open = start(
        ServerConfig {
            bind: "0.0.0.0:0".parse().unwrap(),
            token: None,
            task: "t".into(),
            instruction: "i".into(),
            budget: 1,
            clips: PathBuf::from("/nonexistent"),
            waiting: "paused".into(),
        },
        Arc::clone(&store),
    );
    let err = open.err().unwrap();
    assert!(matches!(err, ServerError::NeedsToken(_)));
    assert!(err.to_string().contains("--token"), "{err}");
    let (server, _, ids, dir) = setup("token", Some("s3cret"));
    let a = server.addr;
    let (st, res) = request(a, "GET", "/api/state", &[], "");
    assert_eq!(st, 401, "{res}");
    assert!(res.contains("token"));
    let (st, _) = request(a, "GET", "/api/state", &["Authorization: Bearer wrong"], "");
    assert_eq!(st, 401);
    let (st, _) = request(
        a,
        "GET",
        "/api/state",
        &["Authorization: Bearer s3cret"],
        "",
    );
    assert_eq!(st, 200);
    let (st, _) = request(a, "GET", "/api/state?token=s3cret", &[], "");
    assert_eq!(st, 200);
    let body = format!(
        "{{\"query_id\":{},\"answer\":\"left\",\"annotator\":\"x\"}}",
        ids[0]
    );
    let (st, _) = request(a, "POST", "/api/label", &[], &body);
    assert_eq!(st, 401, "a label without the token is refused");
    let (st, _) = request(a, "POST", "/api/label?token=s3cret", &[], &body);
    assert_eq!(st, 200);
    drop(server);
    let _ = std::fs::remove_dir_all(dir);
}

/// Random bodies and paths (bytes, JSON of every type, missing and extra fields, huge and
/// negative numbers): the server never panics or answers 5xx, every refusal is a 4xx with an
/// `error` message, and it still serves the page afterwards.
#[test]
fn random_requests_get_a_4xx_with_a_message_never_a_crash() {
    let (server, _store, ids, dir) = setup("fuzz", None);
    let a = server.addr;
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move |n: u64| {
        // xorshift64*: a fixed, portable stream.
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) % n.max(1)
    };
    let values = [
        "0",
        "-1",
        "1e308",
        "99999999999999999999999",
        "3.7",
        "null",
        "true",
        "\"left\"",
        "\"right\"",
        "\"equal\"",
        "\"skip\"",
        "\"\"",
        "\"\\u0000\"",
        "[]",
        "[1,2]",
        "{}",
        "{\"a\":{\"b\":[]}}",
    ];
    let fields = ["query_id", "answer", "annotator", "latency_ms", "extra", ""];
    for case in 0..300 {
        let path = match next(5) {
            0 | 1 => "/api/label".to_string(),
            2 => "/api/undo".to_string(),
            3 => format!(
                "/api/clip/{}",
                ["-1", "abc", "999999999999", "0"][next(4) as usize]
            ),
            _ => format!("/api/clip/{}", ids[next(ids.len() as u64) as usize]),
        };
        let body = match next(3) {
            0 => (0..next(64))
                .map(|_| char::from(32 + next(95) as u8))
                .collect::<String>(),
            1 => values[next(values.len() as u64) as usize].to_string(),
            _ => {
                let mut parts = Vec::new();
                for _ in 0..next(6) {
                    let f = fields[next(fields.len() as u64) as usize];
                    let v = if f == "query_id" && next(2) == 0 {
                        ids[next(ids.len() as u64) as usize].to_string()
                    } else {
                        values[next(values.len() as u64) as usize].to_string()
                    };
                    parts.push(format!("\"{f}\":{v}"));
                }
                format!("{{{}}}", parts.join(","))
            }
        };
        let method = if path.starts_with("/api/clip") {
            "GET"
        } else {
            "POST"
        };
        let (st, res) = request(a, method, &path, &[], &body);
        assert!(
            (200..500).contains(&st),
            "case {case}: {method} {path} {body:?} -> {st} {res}"
        );
        if st >= 400 {
            assert!(
                res.contains("error"),
                "case {case}: {st} without a message: {res}"
            );
        }
    }
    let (st, _) = request(a, "GET", "/api/state", &[], "");
    assert_eq!(st, 200, "the server still answers");
    let _ = std::fs::remove_dir_all(&dir);
}
