"""Ground truth read off the simulation: contacts, the grasp state and the trial outcome.

For tests and benchmarks only: nothing on the robot's side may use this.
"""
from __future__ import annotations

import numpy as np
import mujoco

from .model_builder import FINGER_LINKS, BuiltModel
from affgrasp_objects import ITEM_LABEL

LIFT_THRESHOLD = 0.05  # m: an object counts as lifted above this
HOLD_FORCE = 0.5  # N: per finger, to count as touching with force
CLOSED_Q = 0.001  # m: per-finger opening at or below this is "fully closed"


def contacts(bm: BuiltModel, data: mujoco.MjData) -> list[dict]:
    """Every active contact: geom names and normal force (N)."""
    out = []
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0:
            continue
        mujoco.mj_contactForce(bm.model, data, i, f6)
        out.append({"geom1": bm.geom_name(int(c.geom1)), "geom2": bm.geom_name(int(c.geom2)),
                    "force_n": float(abs(f6[0]))})
    return out


def geom_owners(bm: BuiltModel) -> list[str]:
    """Per geom id, what it belongs to: an object's instance id, else its body's name (a robot
    link, or "world" for the table)."""
    m = bm.model
    return [bm.geom_part[g][0] if g in bm.geom_part else bm.body_name(int(m.geom_bodyid[g]))
            for g in range(m.ngeom)]


def touching(owners: list[str], names: list[str],
             data: mujoco.MjData) -> tuple[set[tuple[str, str]], set[tuple[str, str]]]:
    """The pairs of owners in contact now, two parts of one owner not counted, and the pairs of
    their geoms' names (`names`, per geom id), each pair sorted."""
    pairs, geoms = set(), set()
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        a, b = owners[g1], owners[g2]
        if a != b:
            pairs.add((a, b) if a < b else (b, a))
            x, y = names[g1], names[g2]
            geoms.add((x, y) if x < y else (y, x))
    return pairs, geoms


def finger_contacts(bm: BuiltModel, data: mujoco.MjData) -> dict[str, dict[str, float]]:
    """Per finger link: geom touched -> normal force (N), over active contacts."""
    res: dict[str, dict[str, float]] = {ln: {} for ln in FINGER_LINKS}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0:
            continue
        g1, g2 = int(c.geom1), int(c.geom2)
        for ln, geoms in bm.finger_geoms.items():
            other = g2 if g1 in geoms else g1 if g2 in geoms else None
            if other is None:
                continue
            mujoco.mj_contactForce(bm.model, data, i, f6)
            name = bm.geom_name(other)
            res[ln][name] = res[ln].get(name, 0.0) + float(abs(f6[0]))
    return res


def held_object(bm: BuiltModel, data: mujoco.MjData) -> str | None:
    """The object both fingers press on with force while the fingers are not fully closed."""
    if data.qpos[bm.finger_qadr] <= CLOSED_Q:
        return None
    fc = finger_contacts(bm, data)
    per_finger = []
    for ln in FINGER_LINKS:
        force: dict[str, float] = {}
        for gname, f in fc[ln].items():
            gid = mujoco.mj_name2id(bm.model, mujoco.mjtObj.mjOBJ_GEOM, gname)
            inst = bm.geom_part.get(gid)
            if inst is not None:
                force[inst[0]] = force.get(inst[0], 0.0) + f
        per_finger.append({k for k, f in force.items() if f >= HOLD_FORCE})
    both = per_finger[0] & per_finger[1]
    return sorted(both)[0] if both else None


def part_centre(bm: BuiltModel, data: mujoco.MjData, obj: str, part: str) -> np.ndarray | None:
    """Mean world position of the geoms of `obj`'s `part` (None if it has none)."""
    ps = [data.geom_xpos[g] for g, (o, pt) in bm.geom_part.items() if o == obj and pt == part]
    return np.mean(ps, axis=0) if ps else None


def touch_force(bm: BuiltModel, data: mujoco.MjData, a: str, b: str, b_part: str | None = None) -> float:
    """Total normal force (N) between the geoms of object `a` and those of object `b` (of its
    part `b_part` only, if given)."""
    total = 0.0
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.efc_address < 0:
            continue
        p1, p2 = bm.geom_part.get(int(c.geom1)), bm.geom_part.get(int(c.geom2))
        if p1 is None or p2 is None:
            continue
        for x, y in ((p1, p2), (p2, p1)):
            if x[0] == a and y[0] == b and (b_part is None or y[1] == b_part):
                mujoco.mj_contactForce(bm.model, data, i, f6)
                total += float(abs(f6[0]))
    return total


def handover_state(bm: BuiltModel, data: mujoco.MjData, hand: str) -> dict | None:
    """How a tool is offered to the hand `hand`: the tool the gripper holds (else the tool
    touching the hand), the distance from its handle's centre to the hand, the angle between the
    handle's direction (functional part to handle, horizontal) and the direction from the tool's
    functional part to the hand, and the force of the hand on the handle. None without a tool."""
    tool = held_object(bm, data)
    if tool is None or bm.object_specs[tool].category != "tool":
        tool = next((o for o, spec in bm.object_specs.items()
                     if spec.category == "tool" and touch_force(bm, data, hand, o) > 0.0), None)
    if tool is None:
        return None
    handle = part_centre(bm, data, tool, "grasp")
    functional = part_centre(bm, data, tool, bm.object_specs[tool].affordance)
    h = data.xpos[bm.object_bodies[hand]]
    along, to_hand = (handle - functional)[:2], (h - functional)[:2]
    cos = float(np.dot(along, to_hand) / max(np.linalg.norm(along) * np.linalg.norm(to_hand), 1e-9))
    return {"tool": tool, "handle_to_hand_m": float(np.linalg.norm(handle - h)),
            "handle_angle_deg": float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))),
            "hand_on_handle_n": touch_force(bm, data, hand, tool, "grasp"),
            "held_by_gripper": tool == held_object(bm, data)}


CONTENTS_MARGIN = 0.01  # m above a cavity's rim that still counts as in it (an item heaped up)


def contents(bm: BuiltModel, data: mujoco.MjData) -> tuple[dict[str, list[str]], list[str]]:
    """Where the loose items are: per container with a cavity, the items whose centre lies in
    it; and the items in none (spilled)."""
    items = [o for o, spec in bm.object_specs.items() if spec.category == ITEM_LABEL]
    inside: dict[str, list[str]] = {}
    placed: set[str] = set()
    for oid, spec in bm.object_specs.items():
        if spec.cavity is None:
            continue
        b = bm.object_bodies[oid]
        R, p = data.xmat[b].reshape(3, 3), data.xpos[b]
        inside[oid] = [i for i in items
                       if spec.cavity.holds(R.T @ (data.xpos[bm.object_bodies[i]] - p), CONTENTS_MARGIN)]
        placed.update(inside[oid])
    return inside, [i for i in items if i not in placed]


def part_labels(bm: BuiltModel, seg: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """The sim's part labels of a segmentation render (``CameraRenderer.render_segmentation``):
    per pixel 0 where no object part is seen, else k, the part ``legend[k - 1]`` names
    ("<instance>/<part>", the part as the object library labels it: "grasp", "cut", "target", ...)."""
    geom_ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
    legend: list[str] = []
    label_of_geom = np.zeros(bm.model.ngeom + 1, dtype=np.uint16)  # index -1: nothing seen
    for g, (inst, part) in sorted(bm.geom_part.items()):
        name = f"{inst}/{part}"
        if name not in legend:
            legend.append(name)
        label_of_geom[g] = legend.index(name) + 1
    return label_of_geom[geom_ids], legend


def _pose_in(p_ref, R_ref, p, R) -> list[float]:
    p_rel = R_ref.T @ (p - p_ref)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R_ref.T @ R).reshape(9))
    return [float(v) for v in p_rel] + [float(v) for v in q]


def trial_outcome(bm: BuiltModel, data: mujoco.MjData, initial_positions: dict[str, np.ndarray],
                  sim_time: float | None = None, touched: set[tuple[str, str]] | None = None,
                  touched_geoms: set[tuple[str, str]] | None = None,
                  initial_up: dict[str, np.ndarray] | None = None) -> dict:
    """The JSON-able outcome: objects, lifted ids, contacts, finger contacts, holding, what each
    object touches now, and every pair of things that touched since the scene was loaded ("a|b"), and of their geoms (as
    `contacts` names them), looked at every few physics steps in sim time: a judge that polls
    `contacts` in wall time sees fewer of them the faster the sim runs."""
    p_tcp = data.xpos[bm.tcp_body].copy()
    R_tcp = data.xmat[bm.tcp_body].reshape(3, 3).copy()
    objs = {}
    lifted = []
    for oid, b in bm.object_bodies.items():
        p = data.xpos[b].copy()
        R = data.xmat[b].reshape(3, 3)
        p0 = np.asarray(initial_positions.get(oid, p))
        lift = float(p[2] - p0[2])
        up0 = np.asarray((initial_up or {}).get(oid, R[:, 2]))
        objs[oid] = {
            "type": bm.object_types[oid],
            "position": [float(v) for v in p],
            "quaternion": [float(v) for v in data.xquat[b]],
            "initial_position": [float(v) for v in p0],
            "lift_height": lift,
            # how far its up axis (body z) turned from the start, degrees: a flipped pancake's ~180
            "turned_deg": float(np.degrees(np.arccos(np.clip(np.dot(R[:, 2], up0), -1.0, 1.0)))),
            "pose_in_tcp": _pose_in(p_tcp, R_tcp, p, R),
        }
        if lift > LIFT_THRESHOLD:
            lifted.append(oid)
    fc = finger_contacts(bm, data)
    inside, loose = contents(bm, data)
    owners = geom_owners(bm)
    now, _ = touching(owners, owners, data)
    return {
        "sim_time": float(data.time if sim_time is None else sim_time),
        "objects": objs,
        "lifted": lifted,
        "holding": held_object(bm, data),
        "gripper_opening": float(2.0 * data.qpos[bm.finger_qadr]),
        "tcp_pose": [float(v) for v in p_tcp] + [float(v) for v in data.xquat[bm.tcp_body]],
        "contacts": contacts(bm, data),
        "touched": sorted(f"{a}|{b}" for a, b in (touched or set())),
        # per object, what it touches now: objects by id, robot links by name, the table "world"
        # (what a tool's blade lifted off the table rests on only the tool)
        "touching": {oid: sorted(b if a == oid else a for a, b in now if oid in (a, b))
                     for oid in bm.object_bodies},
        "touched_geoms": [{"geom1": a, "geom2": b} for a, b in sorted(touched_geoms or set())],
        "finger_contacts": {ln: sorted(g) for ln, g in fc.items()},
        "handover": {o: handover_state(bm, data, o) for o, t in bm.object_types.items() if t == "hand"},
        # loose items: per container the ones in it, and the spilled ones
        "contents": inside,
        "loose_items": loose,
    }
