"""Records single steps of a metaworld 3.1.1 task for pbrl's parity test (crates/sim/tests/
metaworld_parity.rs). Runs in its own venv (metaworld pins MuJoCo 3.3.0; scripts/setup makes
$PBRL_CACHE/metaworld-venv).

    metaworld_oracle.py TASK SEED STEPS

The episode's object/goal vector is drawn from the task's reset space with numpy's generator
seeded by SEED, frozen into the env, and the env reset. Then STEPS actions are taken, mixing
metaworld's own scripted expert policy with uniform noise (so that the records include contact,
grasping and success states). Before each step the full simulator state is recorded (time,
qpos, qvel, act, ctrl, qacc_warmstart, mocap pose) with the env's previous-frame buffer; after
it the observation, reward and success, the state the step ended in ("after"), and in how many
of its physics steps MuJoCo found a contact ("contact_substeps"). Prints one JSON object.

"lifted" holds more single steps of the same kind, from every recorded state with each
free-floating object (sweep-into's puck, the hammer) raised LIFT metres and the same action taken,
in a second env of the same episode: the puck always rests on the table, so without them
sweep-into would have no step free of contacts. Tasks without a free joint have none.
"""

import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

import metaworld
from metaworld import policies

# Importing it also patches metaworld's weld reset and, off MuJoCo 3.3.0, mujoco.mj_step.
from metaworld_compat import (CLASSES, EPISODE_CONSTANTS, as_pbrl_simulates, load_state,
                              start_episode)

# Count the physics steps that had a contact: metaworld steps through gymnasium's
# mujoco.mj_step(m, d, nstep=frame_skip), the same as nstep single steps.
CONTACT_SUBSTEPS = [0]
_engine_step = mujoco.mj_step


def counting_step(m, d, nstep=1):
    for _ in range(nstep):
        _engine_step(m, d)
        CONTACT_SUBSTEPS[0] += int(d.ncon > 0)


mujoco.mj_step = counting_step


def sim_state(d):
    return {
        "time": float(d.time),
        "qpos": d.qpos.tolist(),
        "qvel": d.qvel.tolist(),
        "act": d.act.tolist(),
        "ctrl": d.ctrl.tolist(),
        "qacc_warmstart": d.qacc_warmstart.tolist(),
        "mocap_pos": d.mocap_pos.ravel().tolist(),
        "mocap_quat": d.mocap_quat.ravel().tolist(),
    }

LIFT = 0.02


def step_record(env, rec, a):
    """env.step(a) from env's present state, its outcome written into rec."""
    CONTACT_SUBSTEPS[0] = 0
    obs, reward, _, _, info = env.step(a)
    rec["contact_substeps"] = CONTACT_SUBSTEPS[0]
    rec["after"] = sim_state(env.data)
    rec["obs"] = obs.tolist()
    rec["reward"] = float(reward)
    rec["success"] = bool(info["success"])
    return obs


def lifted(task, rand_vec, records):
    """The records' states with every free joint's body raised LIFT, each stepped again."""
    env = CLASSES[task]()
    m = env.model
    free = [m.jnt_qposadr[j] for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        return []
    as_pbrl_simulates(m)
    start_episode(env, rand_vec)
    out = []
    for r in records:
        rec = {k: r[k] for k in ("time", "qpos", "qvel", "act", "ctrl", "qacc_warmstart",
                                 "mocap_pos", "mocap_quat", "prev", "action")}
        rec["qpos"] = list(rec["qpos"])
        for adr in free:
            rec["qpos"][adr + 2] += LIFT
        load_state(env, rec)
        step_record(env, rec, np.array(rec["action"], dtype=np.float32))
        out.append(rec)
    return out


POLICIES = {
    "button-press": policies.SawyerButtonPressV3Policy,
    "door-open": policies.SawyerDoorOpenV3Policy,
    "door-unlock": policies.SawyerDoorUnlockV3Policy,
    "drawer-open": policies.SawyerDrawerOpenV3Policy,
    "window-open": policies.SawyerWindowOpenV3Policy,
    "sweep-into": policies.SawyerSweepIntoV3Policy,
    "hammer": policies.SawyerHammerV3Policy,
}


def main():
    task, seed, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    env = CLASSES[task]()
    as_pbrl_simulates(env.model)
    rng = np.random.default_rng(seed)
    space = env._random_reset_space
    rand_vec = rng.uniform(space.low, space.high, size=space.low.size)
    # sweep-into redraws (with a frozen vector its reset would loop forever) until the puck
    # starts at least 15 cm from the hole; pbrl does the same.
    while task == "sweep-into" and np.linalg.norm(rand_vec[:2] - np.array([0.0, 0.84])) < 0.15:
        rand_vec = rng.uniform(space.low, space.high, size=space.low.size)
    obs = start_episode(env, rand_vec)
    policy = POLICIES[task]()
    m, d = env.model, env.data
    out = {
        "mujoco": mujoco.__version__,
        "metaworld": metaworld.__version__ if hasattr(metaworld, "__version__") else "3.1.1",
        "rand_vec": rand_vec.tolist(),
        "init_tcp": np.asarray(env.init_tcp).tolist(),
        "constants": [float(x) for x in EPISODE_CONSTANTS[task](env)],
        "obs0": obs.tolist(),
        "frame_skip": env.frame_skip,
        "max_path_length": env.max_path_length,
        "records": [],
    }
    for t in range(steps):
        a = policy.get_action(obs)
        if t % 3 == 0:
            a = rng.uniform(-1, 1, size=4)
        a = np.clip(a, -1, 1).astype(np.float32)
        rec = sim_state(d)
        rec["prev"] = np.asarray(env._prev_obs).tolist()
        rec["action"] = a.astype(np.float64).tolist()
        obs = step_record(env, rec, a)
        out["records"].append(rec)
    out["lifted"] = lifted(task, rand_vec, out["records"])
    print(json.dumps(out))


if __name__ == "__main__":
    main()
