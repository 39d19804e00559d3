"""One recorded door-open step taken by this Python's MuJoCo bindings alone (no metaworld code):
loads the model, applies metaworld's weld data and the recorded state, steps as metaworld does,
and prints the hand position next to the recording's. Run it with two MuJoCo versions on the
same recording to see how far the engines themselves are apart after one step.

    PYTHON one_step.py RECORDING.json   (RECORDING from metaworld_oracle.py door-open SEED N)
"""
import json
import sys

import mujoco
import numpy as np

ASSETS = sys.argv[2] if len(sys.argv) > 2 else None


def main():
    rec = json.load(open(sys.argv[1]))
    r = rec["records"][0]
    path = (ASSETS or __import__("os").path.expanduser("~/.cache/pbrl/assets")) + \
        "/metaworld-3.1.1/sawyer_xyz/sawyer_door_pull.xml"
    m = mujoco.MjModel.from_xml_path(path)
    m.eq_data[0][:11] = [0, 0, 0, 0, 0, 0, -1, 0, 0, 0, 5.0]
    if mujoco.__version__ != "3.3.0":
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_MULTICCD)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
        m.opt.ccd_iterations = 50
    d = mujoco.MjData(m)
    m.body_pos[m.body("door").id] = rec["rand_vec"]
    d.time = r["time"]
    d.qpos[:] = r["qpos"]
    d.qvel[:] = r["qvel"]
    d.qacc_warmstart[:] = r["qacc_warmstart"]
    d.mocap_pos[:] = np.array(r["mocap_pos"]).reshape(1, 3)
    d.mocap_quat[:] = np.array(r["mocap_quat"]).reshape(1, 4)
    mujoco.mj_forward(m, d)
    a = np.array(r["action"], dtype=np.float32)
    d.mocap_pos[0] = np.clip(d.mocap_pos[0] + a[:3] * 0.01, [-0.5, 0.4, 0.05], [0.5, 1, 0.5])
    d.mocap_quat[0] = [1, 0, 1, 0]
    d.ctrl[:] = [a[3], -a[3]]
    for _ in range(5):
        mujoco.mj_step(m, d)
    mujoco.mj_rnePostConstraint(m, d)
    mujoco.mj_forward(m, d)
    print(f"MuJoCo {mujoco.__version__}: hand {d.body('hand').xpos.tolist()}, "
          f"recorded (MuJoCo {rec['mujoco']}) {r['obs'][:3]}")


if __name__ == "__main__":
    main()
