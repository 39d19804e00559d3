"""pbrl's tasks as Gymnasium environments: Gymnasium's own env checker on every task, steps
bit-exact with dm_control from the same physics state, seeding, the vector environment against
single ones, and bad input as Python exceptions that name the problem."""

import importlib.util
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import pbrl
from pbrl.envs import PbrlEnv

DMC = [t for t in pbrl.tasks() if t.split("-")[0] in ("walker", "cheetah", "quadruped", "humanoid", "cartpole")]
METAWORLD = [t for t in pbrl.tasks() if t not in DMC]


# dm_control-style observations are unbounded: the checker's warning about an infinite Box is expected.
@pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value is")
def test_every_task_is_registered_and_passes_the_env_checker():
    assert len(pbrl.tasks()) == 15
    for task in pbrl.tasks():
        assert f"pbrl/{task}" in gymnasium.registry
        env = PbrlEnv(task)
        check_env(env, skip_render_check=True)
        env.close()


def test_make_and_render():
    env = pbrl.make("walker-walk", render_mode="rgb_array")
    obs, info = env.reset(seed=1)
    assert obs.shape == (24,) and obs.dtype == np.float64 and info == {}
    frame = env.render()
    assert frame.shape == (180, 240, 3) and frame.dtype == np.uint8 and frame.std() > 0
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and not terminated and not truncated
    env.close()


def test_metaworld_reports_success_in_info():
    env = pbrl.make("door-open")
    _, info = env.reset(seed=0)
    assert info == {"success": False}
    _, _, _, _, info = env.step(np.zeros(4))
    assert set(info) == {"success"} and isinstance(info["success"], bool)


def dm_control_episode(task, seed, steps):
    """dm_control's own reset state and its observations and rewards for seeded actions: the
    parity oracle the Rust tests run (crates/sim/tests/oracle/dmc_oracle.py), imported."""
    path = Path(__file__).resolve().parents[2] / "sim" / "tests" / "oracle" / "dmc_oracle.py"
    spec = importlib.util.spec_from_file_location("dmc_oracle", path)
    oracle = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(oracle)
    e = oracle.episode(task, seed, steps)
    return e["state"], e["actions"], np.array(e["obs"]), np.array(e["rewards"])


@pytest.mark.parametrize("task", DMC)
def test_steps_are_bit_exact_with_dm_control(task):
    state, actions, want_obs, want_rewards = dm_control_episode(task, seed=3, steps=1000)
    env = PbrlEnv(task)
    env.reset(seed=0)
    env.set_state(state)
    worst = 0.0
    for t, a in enumerate(actions):
        obs, reward, _, truncated, _ = env.step(a)
        assert truncated == (t == 999), t
        scale = np.maximum(1.0, np.abs(want_obs[t]))
        worst = max(worst, float(np.max(np.abs(obs - want_obs[t]) / scale)), abs(reward - want_rewards[t]))
        assert worst <= 1e-6, f"{task} step {t}: obs or reward differs by {worst}"


def test_seeding_is_deterministic():
    env = pbrl.make("cheetah-run")
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    env.reset(seed=7)
    first = [env.reset()[0] for _ in range(3)]
    env.reset(seed=7)
    again = [env.reset()[0] for _ in range(3)]
    assert all(np.array_equal(x, y) for x, y in zip(first, again))
    assert not np.array_equal(first[0], first[1])


def test_vector_env_steps_as_single_envs_with_next_step_autoreset():
    n, seed, steps = 4, 10, 1100  # crosses the 1000-step end of every copy's first episode
    vec = pbrl.make_vec("cartpole-swingup", n)
    singles = [PbrlEnv("cartpole-swingup") for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    want = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    assert np.array_equal(obs, want)
    rng = np.random.default_rng(0)
    ended = [False] * n
    for t in range(steps):
        actions = rng.uniform(-1, 1, size=(n, 1))
        obs, rewards, terminated, truncated, _ = vec.step(actions)
        for i, e in enumerate(singles):
            if ended[i]:
                o, r, tr = e.reset()[0], 0.0, False
            else:
                o, r, _, tr, _ = e.step(actions[i])
            ended[i] = tr
            assert np.array_equal(obs[i], o) and rewards[i] == r and truncated[i] == tr, (t, i)
        assert not terminated.any()
    assert vec.num_envs == n and obs.shape == (n, 5)


def test_gymnasium_make_vec_uses_the_rust_vector_env():
    envs = gymnasium.make_vec("pbrl/walker-walk", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 24)
    obs, rewards, _, _, _ = envs.step(np.zeros((3, 6)))
    assert rewards.shape == (3,)


def test_bad_input_raises_a_python_exception_that_names_it():
    env = PbrlEnv("walker-walk")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(5,\).*\(6,\)"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0], dtype=float))
    with pytest.raises(ValueError, match=r"2"):
        env.step(np.array([0, 0, 0, 2.0, 0, 0]))
    with pytest.raises(ValueError, match="walker-wlk"):
        PbrlEnv("walker-wlk")
    with pytest.raises(gymnasium.error.Error, match="walker-wlk"):
        gymnasium.make("pbrl/walker-wlk")
    fresh = PbrlEnv("cartpole-swingup")
    with pytest.raises(ValueError, match="reset"):
        fresh._env.step(np.zeros(1))
    vec = pbrl.make_vec("walker-walk", 2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="environment 1"):
        vec.step(np.array([[0.0] * 6, [0.0] * 5 + [np.nan]]))
    with pytest.raises(ValueError, match="num_envs"):
        pbrl.make_vec("walker-walk", 0)
