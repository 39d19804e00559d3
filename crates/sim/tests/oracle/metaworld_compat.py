"""What pbrl's scripts that run metaworld 3.1.1's own code share (the parity oracle and
benches/metaworld_env_step.py): the task classes by pbrl's task names, and metaworld's weld
reset made to work on MuJoCo versions whose `eq_data` rows have more than 11 fields."""

import mujoco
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


def reset_mocap_welds(self):
    """metaworld's own, writing its 11 weld numbers also where MuJoCo has a 12th field."""
    for i in range(self.model.eq_data.shape[0]):
        if self.model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
            self.model.eq_data[i][:11] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 5.0]


SawyerMocapBase.reset_mocap_welds = reset_mocap_welds
