"""Where MuJoCo 3.3.0 (metaworld's pin) and 3.17 (pbrl's engine) part on Meta-World's mocap weld.

Loads door-open's Sawyer model with metaworld's weld data, gives the arm a velocity, runs
mj_forward and checks the constraint reference acceleration of every row against MuJoCo's
documented formula  aref = -B*vel - K*imp*pos  from the row's own efc_vel, efc_pos and efc_KBIP,
next to the row's -Jdot*qvel (central finite difference of the constraint Jacobian along qvel).
Run it with each version's Python:

    $PBRL_CACHE/metaworld-pinned-venv/bin/python weld_aref.py   # 3.3.0
    $PBRL_CACHE/metaworld-venv/bin/python weld_aref.py          # 3.17.0

Both versions have the same efc_pos, efc_vel and KBIP; 3.3.0's aref is the formula to machine
precision, 3.17's weld rows are the formula minus Jdot*qvel (its joint-limit row, whose
Jacobian is constant, is the formula). pbrl sets the weld rows back to the formula
(physics::WeldReference::WithoutJdotQdot).
"""
import os
import sys

import mujoco
import numpy as np


def jacobian(m, d, qpos):
    """The dense constraint Jacobian at qpos (same velocity and mocap)."""
    e = mujoco.MjData(m)
    e.qpos[:] = qpos
    e.qvel[:] = d.qvel
    e.mocap_pos[:] = d.mocap_pos
    e.mocap_quat[:] = d.mocap_quat
    mujoco.mj_forward(m, e)
    jac = np.zeros((e.nefc, m.nv))
    if mujoco.mj_isSparse(m):
        mujoco.mju_sparse2dense(jac, e.efc_J, e.efc_J_rownnz, e.efc_J_rowadr, e.efc_J_colind)
    else:
        jac[:] = e.efc_J[:e.nefc * m.nv].reshape(e.nefc, m.nv)
    return jac


def main():
    assets = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.environ.get("PBRL_CACHE", os.path.expanduser("~/.cache/pbrl")), "assets")
    m = mujoco.MjModel.from_xml_path(f"{assets}/metaworld-3.1.1/sawyer_xyz/sawyer_door_pull.xml")
    m.eq_data[0][:11] = [0, 0, 0, 0, 0, 0, -1, 0, 0, 0, 5.0]
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    d.qvel[:7] = np.random.default_rng(0).normal(size=7) * 0.3
    mujoco.mj_forward(m, d)
    n = d.nefc
    kbip = d.efc_KBIP[:n]
    formula = -kbip[:, 1] * d.efc_vel[:n] - kbip[:, 0] * kbip[:, 2] * d.efc_pos[:n]
    h = 1e-6
    ahead, behind = d.qpos.copy(), d.qpos.copy()
    mujoco.mj_integratePos(m, ahead, d.qvel, h)
    mujoco.mj_integratePos(m, behind, d.qvel, -h)
    jdot_qvel = (jacobian(m, d, ahead) - jacobian(m, d, behind))[:n] @ d.qvel / (2 * h)
    print(f"MuJoCo {mujoco.__version__}: {n} constraint rows")
    for i in range(n):
        kind = mujoco.mjtConstraint(d.efc_type[i]).name
        print(f"  {kind:22s} vel {d.efc_vel[i]: .6f}  aref {d.efc_aref[i]: .6f}  "
              f"formula {formula[i]: .6f}  residual {d.efc_aref[i] - formula[i]: .3e}  "
              f"-Jdot*qvel {-jdot_qvel[i]: .3e}")


if __name__ == "__main__":
    main()
