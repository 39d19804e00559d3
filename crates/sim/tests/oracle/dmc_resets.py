"""Initial observations of a dm_control 1.0.50 task over seeds 0..N-1, as JSON, so pbrl's
initial-state distribution can be compared with dm_control's.

usage: dmc_resets.py TASK N
"""
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from dm_control import suite


def main():
    name, n = sys.argv[1], int(sys.argv[2])
    domain, task = name.split("-", 1)
    obs = []
    for seed in range(n):
        env = suite.load(domain, task, task_kwargs={"random": seed})
        ts = env.reset()
        obs.append(np.concatenate([np.array([v]) if np.isscalar(v) else np.asarray(v).ravel()
                                   for v in ts.observation.values()]).tolist())
    json.dump({"task": name, "obs": obs}, sys.stdout)


if __name__ == "__main__":
    main()
