//! MuJoCo's renderer through a headless EGL context: frames are not blank, change with the
//! state, and bad sizes or cameras are clear errors; evaluation videos decode to the frames
//! written.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

mod common;

use pbrl_sim::SimError;
use pbrl_sim::render::Camera;

#[test]
fn frame_is_not_blank_and_follows_the_state() {
    let mut env = pbrl_sim::make("walker-walk").unwrap();
    env.reset(0).unwrap();
    let a = env.render(160, 120, &Camera::Index(0)).unwrap();
    assert_eq!((a.width, a.height, a.rgb.len()), (160, 120, 160 * 120 * 3));
    assert!(
        a.distinct_colours() > 50,
        "blank-looking frame: {} colours",
        a.distinct_colours()
    );
    let again = env.render(160, 120, &Camera::Index(0)).unwrap();
    assert_eq!(a, again, "same state, same frame");
    for _ in 0..40 {
        env.step(&[1.0, -1.0, 1.0, -1.0, 1.0, -1.0]).unwrap();
    }
    let b = env.render(160, 120, &Camera::Index(0)).unwrap();
    let changed = a.rgb.iter().zip(&b.rgb).filter(|(x, y)| x != y).count();
    assert!(changed > 300, "only {changed} bytes changed after 40 steps");
    let free = env.render(160, 120, &Camera::Free).unwrap();
    assert_ne!(free, b, "free camera sees another view");
}

#[test]
fn bad_size_and_camera_are_errors() {
    let mut env = pbrl_sim::make("cartpole-swingup").unwrap();
    env.reset(0).unwrap();
    match env.render(0, 10, &Camera::Free) {
        Err(SimError::RenderSize { .. }) => {}
        other => panic!("expected RenderSize, got {other:?}"),
    }
    match env.render(64, 64, &Camera::Named("nope".into())) {
        Err(e @ SimError::UnknownCamera { .. }) => assert!(e.to_string().contains("free"), "{e}"),
        other => panic!("expected UnknownCamera, got {other:?}"),
    }
}

/// The clip copy of a task (no shadows, reflections or multisampling) steps exactly as the task
/// and still draws a real picture.
#[test]
fn clip_copy_has_the_same_physics_and_a_real_picture() {
    for task in ["walker-walk", "cheetah-run", "door-open"] {
        let (mut env, mut clip) = (
            pbrl_sim::make(task).unwrap(),
            pbrl_sim::make_for_clips(task).unwrap(),
        );
        assert_eq!(env.reset(3).unwrap(), clip.reset(3).unwrap());
        let dim = env.spec().action_dim;
        for t in 0..30 {
            let a: Vec<f64> = (0..dim).map(|i| ((t * 7 + i) as f64).sin()).collect();
            assert_eq!(
                env.step(&a).unwrap().observation,
                clip.step(&a).unwrap().observation
            );
        }
        clip.restore_state(&env.save_state()).unwrap();
        let plain = clip.render(160, 120, &Camera::Index(0)).unwrap();
        assert!(
            plain.distinct_colours() > 50,
            "{task}: {} colours",
            plain.distinct_colours()
        );
        let full = env.render(160, 120, &Camera::Index(0)).unwrap();
        assert_ne!(
            plain, full,
            "{task}: the plain picture differs (no shadows)"
        );
    }
}

/// Evaluation videos store each frame as the rectangle that changed, with unchanged pixels
/// transparent: Pillow's APNG decoder must compose exactly the frames that were written (a
/// static background, a square that moves, a frame equal to the one before, one that changes
/// everywhere).
#[test]
fn video_frames_compose_back_to_what_was_written() {
    let (w, h) = (32, 24);
    let frame = |square: Option<(usize, usize)>, shade: u8| {
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let inside = square
                    .is_some_and(|(sx, sy)| (sx..sx + 5).contains(&x) && (sy..sy + 4).contains(&y));
                let p = if inside {
                    [250, 10, 10]
                } else {
                    [shade, (x * 7) as u8, (y * 9) as u8]
                };
                rgb.extend_from_slice(&p);
            }
        }
        pbrl_sim::render::Frame {
            width: w,
            height: h,
            rgb,
        }
    };
    let frames = vec![
        frame(None, 40),
        frame(Some((2, 3)), 40),
        frame(Some((9, 12)), 40),
        frame(Some((9, 12)), 40),
        frame(Some((26, 19)), 40),
        frame(None, 90),
    ];
    let path = std::env::temp_dir().join(format!("pbrl-video-{}.png", std::process::id()));
    pbrl_sim::render::write_apng_video(&path, &frames, 20).unwrap();
    let decoded = common::oracle("apng_frames.py", &[path.to_str().unwrap()]);
    let _ = std::fs::remove_file(&path);
    assert_eq!(decoded["fps"].as_f64(), Some(20.0));
    let got = decoded["frames"].as_array().unwrap();
    assert_eq!(got.len(), frames.len());
    for (i, (g, f)) in got.iter().zip(&frames).enumerate() {
        let g: Vec<u8> = g
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as u8)
            .collect();
        assert!(g == f.rgb, "frame {i} composes to another picture");
    }
}
