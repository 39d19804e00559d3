//! The label store loses nothing: `pbrl labels serve` is SIGKILLed in the middle of a burst of
//! labels; after a restart every label the server had acknowledged is in the store, none twice,
//! and re-posting them is a no-op.

#![allow(clippy::unwrap_used)]

mod common;

use std::net::{SocketAddr, TcpStream};

use common::{free_port, http};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use pbrl_human::store::LabelStore;

fn serve(dir: &std::path::Path, port: u16) -> Child {
    let child = Command::new(env!("CARGO_BIN_EXE_pbrl"))
        .args(["labels", "serve"])
        .arg(dir)
        .args(["--bind", &format!("127.0.0.1:{port}")])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let t0 = Instant::now();
    while TcpStream::connect(addr).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "server did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

#[test]
fn acknowledged_labels_survive_sigkill_and_are_never_duplicated() {
    let dir = std::env::temp_dir().join(format!("pbrl-labels-crash-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let ids = LabelStore::open(&dir.join("labels.sqlite"))
        .unwrap()
        .add_round(0, 0, 2000)
        .unwrap();
    let port = free_port();
    let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut server = serve(&dir, port);
    let acked: Arc<Mutex<Vec<(i64, &'static str)>>> = Arc::default();
    let burst = {
        let (acked, ids) = (Arc::clone(&acked), ids.clone());
        std::thread::spawn(move || {
            for (k, id) in ids.iter().enumerate() {
                let answer = ["left", "right", "equal", "skip"][k % 4];
                let body = format!(
                    "{{\"query_id\":{id},\"answer\":\"{answer}\",\"annotator\":\"burst\",\"latency_ms\":{k}}}"
                );
                match http(addr, "POST", "/api/label", &body) {
                    Some((200, _)) => acked.lock().unwrap().push((*id, answer)),
                    _ => break, // the server is gone
                }
            }
        })
    };
    let t0 = Instant::now();
    while acked.lock().unwrap().len() < 100 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the burst did not get going"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    server.kill().unwrap(); // SIGKILL, mid-burst
    server.wait().unwrap();
    burst.join().unwrap();
    let acked = acked.lock().unwrap().clone();
    assert!(
        acked.len() < ids.len(),
        "the kill came after the burst: nothing was tested"
    );

    let store = LabelStore::open(&dir.join("labels.sqlite")).unwrap();
    let labels = store.labels().unwrap();
    for (id, answer) in &acked {
        let l = labels.iter().find(|l| l.query_id == *id);
        assert!(
            l.is_some_and(|l| l.answer.as_str() == *answer),
            "acknowledged label of query {id} is lost"
        );
    }
    let mut qs: Vec<i64> = labels.iter().map(|l| l.query_id).collect();
    qs.sort_unstable();
    qs.dedup();
    assert_eq!(qs.len(), labels.len(), "a query has two labels");
    // At most the one label in flight at the kill is stored without its answer having arrived.
    assert!(
        labels.len() <= acked.len() + 1,
        "{} stored, {} acknowledged",
        labels.len(),
        acked.len()
    );

    // Restarted, the server resumes: re-posting acknowledged labels changes nothing.
    let mut server = serve(&dir, port);
    for (k, (id, answer)) in acked.iter().enumerate().take(20) {
        let body = format!(
            "{{\"query_id\":{id},\"answer\":\"{answer}\",\"annotator\":\"burst\",\"latency_ms\":{k}}}"
        );
        let (st, res) = http(addr, "POST", "/api/label", &body).unwrap();
        assert_eq!(st, 200, "{res}");
        assert!(res.contains("\"already\":true"), "{res}");
    }
    assert_eq!(store.labels().unwrap().len(), labels.len());
    server.kill().unwrap();
    server.wait().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}
