//! `eval.video`: every evaluation's first episode is a video under RUN/videos, decodable by
//! Pillow with one frame per `eval.video_stride` steps at real-time speed, listed by
//! RUN/videos/index.html; a size the renderer cannot make is refused before the run folder exists.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{output_ok, python_json};

fn pbrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pbrl"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pbrl-videos-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Pillow's view of an animated PNG: (frames per second, number of frames, frame size).
fn decode(video: &Path) -> (f64, usize, usize) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/tests/oracle/apng_frames.py");
    let v = python_json(&script, &[video]);
    let frames = v["frames"].as_array().unwrap();
    (
        v["fps"].as_f64().unwrap(),
        frames.len(),
        frames[0].as_array().unwrap().len(),
    )
}

const RUN: [&str; 15] = [
    "train",
    "--task",
    "cartpole-swingup",
    "--algo",
    "sac",
    "--preset",
    "cpu",
    "steps=2000",
    "seed_steps=500",
    "eval_every=1000",
    "eval_episodes=2",
    "sac.hidden=16",
    "sac.batch=16",
    "--seed",
    "4",
];

#[test]
fn every_evaluation_leaves_a_video_and_the_index_lists_them() {
    let out = tmp("run");
    output_ok(pbrl().args(RUN).arg("--out").arg(&out).args([
        "eval.video=true",
        "eval.video_width=64",
        "eval.video_height=48",
        "eval.video_stride=25",
    ]));
    let index = std::fs::read_to_string(out.join("videos/index.html")).unwrap();
    for step in [1000, 2000] {
        let name = format!("eval-step-{step:09}.png");
        let (fps, frames, bytes) = decode(&out.join("videos").join(&name));
        // cartpole: 1000 steps of 0.01 s; every 25th step and the reset = 41 frames at 4 fps.
        assert_eq!((frames, bytes), (41, 64 * 48 * 3), "{name}");
        assert!((fps - 4.0).abs() < 1e-9, "{name}: {fps} fps");
        assert!(index.contains(&name), "index.html does not list {name}");
    }
    // Filming touches no random stream: the same run without videos evaluates the same.
    let plain = tmp("plain");
    output_ok(pbrl().args(RUN).arg("--out").arg(&plain));
    let eval = |d: &Path| std::fs::read_to_string(d.join("eval.csv")).unwrap();
    assert_eq!(eval(&out), eval(&plain));
    assert!(!plain.join("videos").exists());
    for d in [out, plain] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_video_size_the_renderer_cannot_make_is_refused_before_the_run_exists() {
    let out = tmp("bad");
    let run = pbrl()
        .args([
            "train",
            "--task",
            "cartpole-swingup",
            "eval.video=true",
            "eval.video_width=1000",
            "eval.video_stride=0",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        err.contains("eval.video_width = 1000") && err.contains("eval.video_stride = 0"),
        "both bad values named: {err}"
    );
    assert!(!out.exists(), "the run folder was created");
}
