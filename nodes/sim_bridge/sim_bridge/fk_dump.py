"""Forward-kinematics ground truth for the Rust kinematics test.

    python -m sim_bridge.fk_dump --urdf PATH --n 100 --seed 0 --out FILE.json

Builds the same model as the bridge (no scene objects), draws ``n`` joint configurations uniformly
inside the URDF limits (the 6 arm joints and left_finger_joint; right_finger_joint follows it as
the URDF mimic says), runs mj_kinematics and writes, per sample, the world (= base_link) pose of
every body that is a URDF link:

    {"urdf": PATH, "seed": S, "joint_names": [...],
     "samples": [{"q": {joint: value}, "bodies": {link: {"xyz": [x, y, z], "quat_wxyz": [w, x, y, z]}}}]}
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import mujoco
import numpy as np

from .model_builder import ARM_JOINTS, FINGER_JOINT, MIMIC_JOINT, build_model
from .urdf import UrdfError


def dump(urdf: str, n: int, seed: int) -> dict:
    bm = build_model(urdf)
    m = bm.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    names = list(ARM_JOINTS) + [FINGER_JOINT]
    mimic = bm.urdf.joints[MIMIC_JOINT]
    samples = []
    for _ in range(n):
        q = {j: float(rng.uniform(bm.urdf.joints[j].lower, bm.urdf.joints[j].upper)) for j in names}
        q[MIMIC_JOINT] = mimic.mimic_multiplier * q[FINGER_JOINT] + mimic.mimic_offset
        d.qpos[:] = m.qpos0
        for j, v in q.items():
            d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]] = v
        mujoco.mj_kinematics(m, d)
        bodies = {link: {"xyz": [float(v) for v in d.xpos[b]], "quat_wxyz": [float(v) for v in d.xquat[b]]}
                  for link, b in bm.link_bodies.items()}
        samples.append({"q": q, "bodies": bodies})
    return {"urdf": str(urdf), "seed": seed, "joint_names": names + [MIMIC_JOINT], "samples": samples}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_bridge.fk_dump", description=__doc__.split("\n")[0])
    ap.add_argument("--urdf", required=True)
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    try:
        res = dump(a.urdf, a.n, a.seed)
    except (UrdfError, ValueError) as e:
        print(f"fk_dump: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=1))
    print(f"wrote {len(res['samples'])} samples of {len(res['samples'][0]['bodies'])} links to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
