"""The parity oracle: runs a task in dm_control 1.0.50 (the setup venv) and prints, as JSON,
its physics state after reset and the observations and rewards for a seeded sequence of random
actions, so pbrl can be driven from the same state with the same actions and compared.

usage: dmc_oracle.py TASK SEED STEPS       (TASK as pbrl spells it: walker-walk, cartpole-swingup)
"""
import json
import os
import sys

# No display here; dm_control only needs a GL backend name to import.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from dm_control import suite


def flatten(obs):
    # dmc2gym's _flatten_obs: the dict's values in key order, scalars as 1-vectors.
    return np.concatenate([np.array([v]) if np.isscalar(v) else np.asarray(v).ravel() for v in obs.values()])


def episode(name, seed, steps):
    """dm_control's physics state after reset, its first observation, and the observations,
    rewards and ends for `steps` seeded random actions in [-1, 1] (the actions too)."""
    domain, task = name.split("-", 1)
    env = suite.load(domain, task, task_kwargs={"random": seed})
    ts = env.reset()
    m, d = env.physics.model.ptr, env.physics.data.ptr
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    aspec = env.action_spec()
    lo, hi = aspec.minimum.astype(np.float64), aspec.maximum.astype(np.float64)
    rng = np.random.RandomState(seed)
    actions = rng.uniform(-1.0, 1.0, size=(steps, aspec.shape[0]))
    out = {
        "state": state,
        "obs0": flatten(ts.observation),
        "step_limit": float(env._step_limit),
        "n_sub_steps": int(env._n_sub_steps),
        "actions": actions,
        "obs": [],
        "rewards": [],
        "last": [],
    }
    for a in actions:
        # dmc2gym's _convert_action: [-1, 1] -> the actuators' ranges.
        ts = env.step((a + 1.0) / 2.0 * (hi - lo) + lo)
        out["obs"].append(flatten(ts.observation))
        out["rewards"].append(float(ts.reward))
        out["last"].append(bool(ts.last()))
    return out


def main():
    name, seed, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    e = episode(name, seed, steps)
    out = {
        "task": name,
        "mujoco": mujoco.__version__,
        "state": e["state"].tolist(),
        "obs0": e["obs0"].tolist(),
        "step_limit": e["step_limit"],
        "n_sub_steps": e["n_sub_steps"],
        "actions": e["actions"].tolist(),
        "obs": [o.tolist() for o in e["obs"]],
        "rewards": e["rewards"],
        "last": e["last"],
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
