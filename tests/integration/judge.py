"""Ground-truth judgements shared by the integration tests and the trial runner
(tests/bench/trials.py), from the sim's `trial_outcome`."""
from __future__ import annotations

import math

import numpy as np

MOVED_M = 0.02
TIPPED_DEG = 20.0


def up_axis(q) -> np.ndarray:
    """The body's z axis in the world, from its (w, x, y, z) quaternion."""
    w, x, y, z = q
    return np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)])


def collateral(before: dict, after: dict, spared: set[str]) -> dict[str, str]:
    """Objects other than `spared` (and loose items, which a task may move) that moved more than
    MOVED_M or tipped more than TIPPED_DEG between two outcomes."""
    hit = {}
    for oid, b in before["objects"].items():
        if oid in spared or oid not in after["objects"] or b.get("type") == "bean":
            continue
        a = after["objects"][oid]
        moved = float(np.linalg.norm(np.subtract(a["position"], b["position"])))
        cos = float(np.clip(np.dot(up_axis(a["quaternion"]), up_axis(b["quaternion"])), -1, 1))
        tilt = math.degrees(math.acos(cos))
        if moved > MOVED_M or tilt > TIPPED_DEG:
            hit[oid] = f"moved {moved * 100:.1f} cm, tilted {tilt:.0f} deg"
    return hit


def touched(touches: list[list[dict]], tool_part: str, target: str) -> bool:
    """Whether any contact of any outcome's list joined a geom of `tool_part` ("knife_1/cut/") and
    one of `target` ("cake_1/")."""
    return any((tool_part in k["geom1"] and k["geom2"].startswith(target)) or
               (tool_part in k["geom2"] and k["geom1"].startswith(target))
               for contacts in touches for k in contacts)
