"""What pbrl's scripts that run metaworld 3.1.1's own code share (the parity oracle and
benches/metaworld_env_step.py): the task classes by pbrl's task names, metaworld's weld reset
made to work on MuJoCo versions whose `eq_data` rows have more than 11 fields, starting an
episode from a given object/goal vector and loading a recorded state, and, on a MuJoCo
other than metaworld's pinned 3.3.0, the step pbrl takes there: the mocap weld's reference
acceleration as 3.3.0 forms it (without the J'·qvel term newer versions add)."""

import mujoco
import numpy as np
from metaworld import envs
from metaworld.sawyer_xyz_env import SawyerMocapBase

CLASSES = {
    "button-press": envs.SawyerButtonPressEnvV3,
    "door-open": envs.SawyerDoorEnvV3,
    "door-unlock": envs.SawyerDoorUnlockEnvV3,
    "drawer-open": envs.SawyerDrawerOpenEnvV3,
    "window-open": envs.SawyerWindowOpenEnvV3,
    "sweep-into": envs.SawyerSweepIntoGoalEnvV3,
    "hammer": envs.SawyerHammerEnvV3,
}

# Each task's episode constants, set by its reset from the settled simulator, in the order of
# the pbrl task's `save()`: a state restored into pbrl carries metaworld's own.
EPISODE_CONSTANTS = {
    "button-press": lambda env: [*env._target_pos, env._obj_to_target_init],
    "door-open": lambda env: [],
    "door-unlock": lambda env: list(env._target_pos),
    "drawer-open": lambda env: [],
    "window-open": lambda env: list(env.window_handle_pos_init),
    "sweep-into": lambda env: list(env.obj_init_pos),
    "hammer": lambda env: list(env._target_pos),
}


def reset_mocap_welds(self):
    """metaworld's own, writing its 11 weld numbers also where MuJoCo has a 12th field."""
    for i in range(self.model.eq_data.shape[0]):
        if self.model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            self.model.eq_data[i][:11] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0]


SawyerMocapBase.reset_mocap_welds = reset_mocap_welds


def as_pbrl_simulates(model):
    """On a MuJoCo other than 3.3.0, the options pbrl sets to simulate as metaworld's pinned
    3.3.0 defaults (crates/sim/src/metaworld/mod.rs, prepare_model); on 3.3.0 nothing."""
    if mujoco.__version__ != "3.3.0":
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
        model.opt.ccd_iterations = 50


def start_episode(env, rand_vec):
    """Resets env (made with as_pbrl_simulates applied) to the episode of object/goal vector
    rand_vec, frozen so that the reset does not draw another; returns the reset observation."""
    env._last_rand_vec = np.asarray(rand_vec)
    env._freeze_rand_vec = True
    env._set_task_called = True
    obs, _ = env.reset()
    return obs


def load_state(env, rec):
    """Puts a recorded pre-step state (metaworld_oracle.py's record: time, qpos, qvel, act,
    ctrl, qacc_warmstart, mocap pose, previous-frame buffer) into env."""
    d = env.data
    d.time = rec["time"]
    for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
        getattr(d, name)[:] = rec[name]
    d.mocap_pos[:] = np.array(rec["mocap_pos"]).reshape(-1, 3)
    d.mocap_quat[:] = np.array(rec["mocap_quat"]).reshape(-1, 4)
    env._prev_obs = np.array(rec["prev"])


def weld_reference_as_330(m, d):
    """After mj_step1: every connect/weld row's efc_aref = -B*vel - K*imp*pos (3.3.0's)."""
    n = d.nefc
    rows = np.flatnonzero(d.efc_type[:n] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
    rows = [i for i in rows if m.eq_type[d.efc_id[i]] in
            (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_WELD))]
    k = d.efc_KBIP
    for i in rows:
        d.efc_aref[i] = -k[i, 1] * d.efc_vel[i] - k[i, 0] * k[i, 2] * d.efc_pos[i]


def mj_step_as_330(m, d, nstep=1):
    for _ in range(nstep):
        mujoco.mj_step1(m, d)
        weld_reference_as_330(m, d)
        mujoco.mj_step2(m, d)


if mujoco.__version__ != "3.3.0":
    mujoco.mj_step = mj_step_as_330
