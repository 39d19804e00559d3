//! Bad input gets a clear error that names the value and the fix, and never reaches MuJoCo.

#![allow(clippy::unwrap_used)] // a test that cannot set up should fail loudly

use pbrl_sim::SimError;

#[test]
fn unknown_task_lists_known_ones() {
    let err = pbrl_sim::make("walker-wlk").err().expect("must fail");
    let msg = err.to_string();
    assert!(
        msg.contains("walker-wlk")
            && msg.contains("walker-walk")
            && msg.contains("cartpole-swingup"),
        "{msg}"
    );
}

#[test]
fn actions_out_of_bounds_or_nan_are_rejected_and_the_episode_goes_on() {
    let mut env = pbrl_sim::make("cartpole-swingup").unwrap();
    assert!(matches!(env.step(&[0.0]), Err(SimError::NotReset { .. })));
    env.reset(1).unwrap();
    for bad in [1.5, -1.0001, f64::NAN, f64::INFINITY] {
        match env.step(&[bad]) {
            Err(SimError::ActionOutOfBounds {
                index: 0, value, ..
            }) => {
                assert!(value.is_nan() == bad.is_nan());
            }
            other => panic!("action {bad}: expected ActionOutOfBounds, got {other:?}"),
        }
    }
    assert!(matches!(
        env.step(&[0.0, 0.0]),
        Err(SimError::ActionDim {
            expected: 1,
            got: 2,
            ..
        })
    ));
    // Nothing bad reached the simulation: the episode continues from where it was.
    let t = env.step(&[1.0]).unwrap();
    assert!(t.observation.iter().all(|x| x.is_finite()));
}

#[test]
fn episode_is_1000_steps_then_needs_a_reset() {
    let mut env = pbrl_sim::make("cartpole-swingup").unwrap();
    env.reset(2).unwrap();
    for t in 1..=1000 {
        let tr = env.step(&[0.3]).unwrap();
        assert_eq!(tr.done, t == 1000);
    }
    assert!(matches!(
        env.step(&[0.3]),
        Err(SimError::EpisodeOver { steps: 1000, .. })
    ));
    env.reset(3).unwrap();
    assert!(env.step(&[0.3]).is_ok());
}

#[test]
fn same_seed_same_episode_other_seed_other_start() {
    let mut a = pbrl_sim::make("walker-walk").unwrap();
    let mut b = pbrl_sim::make("walker-walk").unwrap();
    assert_eq!(a.reset(11).unwrap(), b.reset(11).unwrap());
    assert_ne!(a.reset(12).unwrap(), b.reset(13).unwrap());
}

#[test]
fn specs_match_dmc2gym() {
    for (task, obs, act) in [
        ("walker-walk", 24, 6),
        ("cheetah-run", 17, 6),
        ("quadruped-walk", 78, 12),
        ("humanoid-stand", 67, 21),
        ("cartpole-swingup", 5, 1),
    ] {
        let env = pbrl_sim::make(task).unwrap();
        let s = env.spec();
        assert_eq!(
            (s.observation_dim, s.action_dim, s.episode_length),
            (obs, act, 1000),
            "{task}"
        );
    }
}

#[test]
fn restored_state_continues_bit_identically() {
    for task in pbrl_sim::task_names() {
        let mut a = pbrl_sim::make(task).unwrap();
        let mut b = pbrl_sim::make(task).unwrap();
        a.reset(5).unwrap();
        let dim = a.spec().action_dim;
        let action = |t: usize| -> Vec<f64> {
            (0..dim)
                .map(|i| ((t * 7 + i * 3) as f64 * 0.37).sin())
                .collect()
        };
        for t in 0..137 {
            a.step(&action(t)).unwrap();
        }
        b.reset(99).unwrap();
        b.restore_state(&a.save_state()).unwrap();
        for t in 137..400 {
            let (x, y) = (a.step(&action(t)).unwrap(), b.step(&action(t)).unwrap());
            assert_eq!(x.observation, y.observation, "{task}: step {t}");
            assert_eq!(x.done, y.done);
        }
    }
}
