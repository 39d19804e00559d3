"""dm_control's own `env.step` rate on a task, for `pbrl bench env` to print beside pbrl's.

usage: dmc_env_step.py TASK STEPS SEED REPEAT   prints JSON {"steps_per_s": [one per repeat], ...}
Random actions are drawn before timing; episodes are reset when they end, as pbrl's bench does.
"""
import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from dm_control import suite


def main():
    name, steps, seed, repeat = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    domain, task = name.split("-", 1)
    env = suite.load(domain, task, task_kwargs={"random": seed})
    spec = env.action_spec()
    actions = np.random.RandomState(seed).uniform(spec.minimum, spec.maximum, size=(steps, spec.shape[0]))
    rates = []
    for _ in range(repeat):
        env.reset()
        t0 = time.perf_counter()
        for a in actions:
            if env.step(a).last():
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    json.dump({"steps_per_s": rates, "steps": steps}, sys.stdout)


if __name__ == "__main__":
    main()
