"""The motion of one video, frame by frame: the head camera sways, the hand comes in from below,
closes on the tool's handle (the *contact frame*), lifts it, carries it to the target and uses it
there (the *use contact frame*). Pure numpy: poses only, no rendering."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import look_at, mat_quat

IDLE, APPROACH, LIFT, CARRY, DESCEND, HOLD = 3, 14, 10, 14, 8, 6


@dataclass
class Frame:
    hand_pos: np.ndarray
    hand_quat: np.ndarray
    tool_pos: np.ndarray
    tool_quat: np.ndarray
    cam_pos: np.ndarray
    cam_R: np.ndarray
    hand_contact: bool  # the hand holds the tool
    use_contact: bool  # the tool's functional part touches the target


@dataclass
class Script:
    frames: list
    contact: int  # index of the first frame in which the hand holds the tool
    lift_end: int
    use_contact: int | None  # index of the first frame in which the tool touches the target


def _smooth(t: float) -> float:
    t = min(max(t, 0.0), 1.0)
    return t * t * (3 - 2 * t)


def _yaw_R(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _camera(rng: np.random.Generator, n: int):
    eye0 = np.array([rng.uniform(-0.03, 0.03), rng.uniform(0.0, 0.05), rng.uniform(0.42, 0.47)])
    look0 = np.array([rng.uniform(-0.03, 0.03), rng.uniform(0.33, 0.38), 0.0])
    w = rng.uniform(0.05, 0.15, 6)
    ph = rng.uniform(0, 2 * math.pi, 6)
    out = []
    for t in range(n):
        s = np.sin(w * t + ph)
        eye = eye0 + 0.012 * s[:3]
        look = look0 + 0.02 * s[3:] * np.array([1.0, 1.0, 0.3])
        out.append((eye, look_at(eye, look)))
    return out


def make_script(rng: np.random.Generator, scene) -> Script:
    spec = scene.spec
    R_tool = _yaw_R(spec.tool_yaw)
    axis = R_tool[:, 0]
    n = np.array([-axis[1], axis[0], 0.0])
    if n[1] < 0:  # fingers point away from the camera, the forearm comes from it
        n = -n
    R_hand = np.stack([n, np.cross([0.0, 0.0, 1.0], n), [0.0, 0.0, 1.0]], axis=1)
    q_hand = mat_quat(R_hand)
    grasp_w = spec.tool_pos + R_tool @ scene.grasp_centroid
    H0 = np.array([grasp_w[0], grasp_w[1], spec.tool_pos[2] + scene.grasp_top + 0.012])
    # the tool relative to the hand, fixed from the contact frame on
    rel_R = R_hand.T @ R_tool
    rel_p = R_hand.T @ (spec.tool_pos - H0)
    q_tool0 = mat_quat(R_tool)

    idle = np.array([0.25, 0.0, 0.28]) + rng.uniform(-0.03, 0.03, 3)
    pre = H0 + np.array([0.0, 0.0, 0.025]) - 0.08 * n + rng.uniform(-0.01, 0.01, 3) * [1, 1, 0]
    hand_path = [idle.copy() for _ in range(IDLE)]
    for k in range(1, APPROACH + 1):
        t = k / APPROACH
        if t < 0.85:
            u = _smooth(t / 0.85)
            hand_path.append(idle + u * (pre - idle))
        else:
            u = (t - 0.85) / 0.15
            hand_path.append(pre + u * (H0 - pre))
    contact = len(hand_path) - 1
    H1 = H0 + np.array([0.0, 0.0, 0.10])
    for k in range(1, LIFT + 1):
        hand_path.append(H0 + _smooth(k / LIFT) * (H1 - H0))
    lift_end = len(hand_path) - 1
    use_contact = None
    if spec.target is not None:
        # the functional part's centroid goes over the target's near edge, then down to its top
        F0 = spec.tool_pos + R_tool @ scene.functional_centroid  # at rest, before the grasp
        f_above_bottom = F0[2] - (spec.tool_pos[2] + scene.tool_lo[2])
        towards = spec.tool_pos[:2] - spec.target_pos[:2]
        towards /= np.linalg.norm(towards)
        P = spec.target_pos[:2] + towards * 0.35 * scene.target_radius
        F_hover = np.array([P[0], P[1], scene.target_top + f_above_bottom + 0.07])
        F_touch = np.array([P[0], P[1], scene.target_top + f_above_bottom + 0.003])
        off = F0 - H0  # functional centroid relative to the hand (orientation is kept)
        H2, H3 = F_hover - off, F_touch - off
        for k in range(1, CARRY + 1):
            hand_path.append(H1 + _smooth(k / CARRY) * (H2 - H1))
        for k in range(1, DESCEND + 1):
            hand_path.append(H2 + (k / DESCEND) * (H3 - H2))
        use_contact = len(hand_path) - 1
        for k in range(1, HOLD + 1):  # a few strokes along the tool's axis
            hand_path.append(H3 + axis * 0.015 * math.sin(k * 1.3))
    else:
        H2 = H1 + np.array([0.06, -0.04, 0.03])
        for k in range(1, CARRY + 1):
            hand_path.append(H1 + _smooth(k / CARRY) * (H2 - H1))

    cams = _camera(rng, len(hand_path))
    frames = []
    for i, H in enumerate(hand_path):
        held = i >= contact
        if held:
            tool_R = R_hand @ rel_R
            tool_p = H + R_hand @ rel_p
            tq = mat_quat(tool_R)
        else:
            tool_p, tq = spec.tool_pos.copy(), q_tool0
        frames.append(Frame(H.copy(), q_hand, tool_p, tq, cams[i][0], cams[i][1], held,
                            use_contact is not None and i >= use_contact))
    return Script(frames, contact, lift_end, use_contact)
