//! MuJoCo's renderer through a headless EGL context: frames are not blank, change with the
//! state, and bad sizes or cameras are clear errors.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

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
