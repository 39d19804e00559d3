"""How two MuJoCo versions' collision detection differ on the same Meta-World states.

    PYTHON contact_diff.py TASK RECORDING.json OUT.json   # the contacts of every recorded state
    python3 contact_diff.py --compare A.json B.json       # per geom pair, where they differ
    python3 contact_diff.py --show A.json B.json STATE    # one state's contacts in both
    PYTHON contact_diff.py --box-depth                    # box-box depth against a known overlap

RECORDING is metaworld_oracle.py's output. Each recorded pre-step state is loaded into metaworld's
own env (this Python's metaworld and MuJoCo), mj_forward runs, and every contact is written out
(geom pair, distance, normal, position). Run it with the pinned venv (MuJoCo 3.3.0) and with the
parity venv (3.17.0), then compare: same positions in, so every difference is the collision code.
CCD_TOLERANCE=1e-12 in the environment sets the convex-collision tolerance of the dump (default
the model's, 1e-6).

--box-depth tells which version's box-box depth is right: a small box lowered into a large one by
a known overlap, the contact depths this Python's MuJoCo reports.
"""
import collections
import json
import os
import sys


def dump(task, recording, out):
    import mujoco

    from metaworld_compat import CLASSES, as_pbrl_simulates, load_state, start_episode

    rec = json.load(open(recording))
    env = CLASSES[task]()
    as_pbrl_simulates(env.model)
    if "CCD_TOLERANCE" in os.environ:
        env.model.opt.ccd_tolerance = float(os.environ["CCD_TOLERANCE"])
    start_episode(env, rec["rand_vec"])
    m, d = env.model, env.data

    def label(g):
        kind = mujoco.mjtGeom(m.geom_type[g]).name.removeprefix("mjGEOM_").lower()
        return f"{m.geom(g).name or g}({kind})"

    states = []
    for r in rec["records"]:
        load_state(env, r)
        mujoco.mj_forward(m, d)
        states.append([{"pair": f"{label(c.geom1)}-{label(c.geom2)}", "dist": float(c.dist),
                        "normal": c.frame[:3].tolist(), "pos": c.pos.tolist()}
                       for c in d.contact[:d.ncon]])
    json.dump({"mujoco": mujoco.__version__, "states": states}, open(out, "w"))


def compare(a_path, b_path):
    a, b = json.load(open(a_path)), json.load(open(b_path))
    print(f"MuJoCo {a['mujoco']} vs {b['mujoco']}, {len(a['states'])} states")
    stats = collections.defaultdict(lambda: [0, 0, 0, 0.0, 0.0])
    for sa, sb in zip(a["states"], b["states"]):
        by_a, by_b = collections.defaultdict(list), collections.defaultdict(list)
        for c in sa:
            by_a[c["pair"]].append(c)
        for c in sb:
            by_b[c["pair"]].append(c)
        for pair in set(by_a) | set(by_b):
            s = stats[pair]
            s[0] += 1
            if len(by_a[pair]) != len(by_b[pair]):
                s[1] += 1
                continue
            key = lambda c: tuple(round(x, 4) for x in c["pos"])  # noqa: E731
            dist = normal = 0.0
            for u, v in zip(sorted(by_a[pair], key=key), sorted(by_b[pair], key=key)):
                dist = max(dist, abs(u["dist"] - v["dist"]))
                normal = max(normal, max(abs(x - y) for x, y in zip(u["normal"], v["normal"])))
            s[2] += int(max(dist, normal) > 1e-9)
            s[3], s[4] = max(s[3], dist), max(s[4], normal)
    print(f"{'geom pair':44s} states  count differs  values differ  worst |dist|  worst |normal|")
    for pair, (n, k, j, dist, normal) in sorted(stats.items(), key=lambda x: -x[1][0]):
        print(f"{pair:44s} {n:6d} {k:14d} {j:14d} {dist:13.1e} {normal:15.1e}")


def show(a_path, b_path, state):
    for path in (a_path, b_path):
        o = json.load(open(path))
        for c in sorted(o["states"][state], key=lambda c: (c["pair"], c["pos"])):
            pos = ", ".join(f"{x:.4f}" for x in c["pos"])
            normal = ", ".join(f"{x:.6f}" for x in c["normal"])
            print(f"MuJoCo {o['mujoco']:7s} {c['pair']:40s} dist {c['dist']: .6e}  "
                  f"normal [{normal}]  at [{pos}]")


BOX_ON_BOX = """<mujoco><worldbody>
  <geom type="box" size=".2 .2 .05" pos="0 0 -.05"/>
  <body pos="0 0 {z}"><freejoint/><geom type="box" size=".01 .02 .01"/></body>
</worldbody></mujoco>"""


def box_depth():
    import mujoco

    for overlap in (1e-3, 2e-4, 1e-5):
        m = mujoco.MjModel.from_xml_string(BOX_ON_BOX.format(z=0.01 - overlap))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        depths = ", ".join(f"{-c.dist:.6e}" for c in d.contact[:d.ncon])
        print(f"MuJoCo {mujoco.__version__}: overlap {overlap:.6e}, {d.ncon} contacts of depth "
              f"{depths}")


if __name__ == "__main__":
    if sys.argv[1] == "--box-depth":
        box_depth()
        sys.exit()
    if sys.argv[1] == "--compare":
        compare(sys.argv[2], sys.argv[3])
    elif sys.argv[1] == "--show":
        show(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        dump(*sys.argv[1:4])
