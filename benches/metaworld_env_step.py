"""metaworld 3.1.1's own `env.step` rate on a task, for `pbrl bench env` to print beside pbrl's.
Runs in the venv where scripts/setup installs metaworld as its users do (its pinned MuJoCo 3.3.0).

usage: metaworld_env_step.py TASK STEPS SEED REPEAT   prints JSON {"steps_per_s": [...], ...}
Random actions are drawn before timing; episodes (500 steps) are reset when they end, as pbrl's
bench does. The env is made as B-Pref/QPA's make_metaworld_env makes it (object positions
redrawn at each reset).
"""
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

# metaworld's task classes, shared with the parity oracle.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "crates", "sim",
                                "tests", "oracle"))
from metaworld_compat import CLASSES  # noqa: E402


def main():
    name, steps, seed, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    env = CLASSES[name]()
    env._freeze_rand_vec = False
    env._set_task_called = True
    env.seed(seed)
    actions = np.random.RandomState(seed).uniform(-1, 1, size=(steps, 4)).astype(np.float32)
    rates = []
    for _ in range(repeat):
        env.reset()
        t0 = time.perf_counter()
        for a in actions:
            _, _, _, truncated, _ = env.step(a)
            if truncated:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    json.dump({"steps_per_s": rates, "steps": steps, "mujoco": mujoco.__version__}, sys.stdout)


if __name__ == "__main__":
    main()
