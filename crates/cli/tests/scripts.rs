//! The scripts whose output the documents quote, run on inputs whose answer is known.
//!
//! `scripts/event-times` reads a run's TensorBoard event file for the cost figures of
//! docs/results: here it reads a file of hand-made records (wall times and steps chosen so every
//! gap is known), including an event without a step and one with a summary field it must skip.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

/// One TFRecord of an `Event`: wall_time (field 1), step (field 2) when given, and a
/// length-delimited field 5 (a summary's bytes) the reader must step over. The CRCs are zero: the
/// script does not check them.
fn record(wall: f64, step: Option<u64>) -> Vec<u8> {
    let mut event = vec![1 << 3 | 1];
    event.extend_from_slice(&wall.to_le_bytes());
    if let Some(step) = step {
        varint(&mut event, 2 << 3);
        varint(&mut event, step);
    }
    varint(&mut event, 5 << 3 | 2);
    varint(&mut event, 3);
    event.extend_from_slice(&[0xff, 0x01, 0x80]);
    let mut out = (event.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&[0; 4]);
    out.extend_from_slice(&event);
    out.extend_from_slice(&[0; 4]);
    out
}

fn event_times(args: &[&str]) -> Output {
    Command::new("python3")
        .arg(repo().join("scripts/event-times"))
        .args(args)
        .output()
        .unwrap()
}

fn run_folder(name: &str, records: &[(f64, Option<u64>)]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pbrl-event-times-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let bytes: Vec<u8> = records.iter().flat_map(|&(w, s)| record(w, s)).collect();
    std::fs::write(dir.join("events.out.tfevents.1000.pbrl"), bytes).unwrap();
    dir
}

#[test]
fn event_times_lists_the_gaps_and_drops_the_named_ones() {
    let run = run_folder(
        "gaps",
        &[
            (999.0, None), // file_version: no step, not counted
            (1000.0, Some(0)),
            (1010.0, Some(1000)),
            (1200.0, Some(1000)), // a 190 s query round
            (1210.0, Some(2000)),
            (5000.0, Some(3000)), // 3790 s: the run stood stopped
            (5010.2, Some(4000)),
        ],
    );
    let out = event_times(&["--drop", "2000", run.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].ends_with(": 4010 s from step 0 to step 4000"),
        "{text}"
    );
    assert_eq!(
        &lines[1..],
        [
            "  step 1000 -> 1000: 190 s",
            "  step 2000 -> 3000: 3790 s  (dropped)",
            "  span less the dropped gaps: 220 s",
        ],
        "{text}"
    );

    let wrong = event_times(&["--drop", "1500", run.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(
        !wrong.status.success() && err.contains("step(s) [1500]"),
        "{err}"
    );
    std::fs::remove_dir_all(run).unwrap();
}

#[test]
fn event_times_names_a_cut_file_and_a_folder_without_one() {
    let mut bytes = record(1000.0, Some(0));
    bytes.extend_from_slice(&record(1010.0, Some(1000))[..20]);
    let run = run_folder("cut", &[]);
    std::fs::write(run.join("events.out.tfevents.1000.pbrl"), bytes).unwrap();
    let out = event_times(&[run.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("is cut off"), "{err}");

    std::fs::remove_file(run.join("events.out.tfevents.1000.pbrl")).unwrap();
    let out = event_times(&[run.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("has no events.out.tfevents"),
        "{err}"
    );
    std::fs::remove_dir_all(run).unwrap();
}
