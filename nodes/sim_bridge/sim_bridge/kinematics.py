"""Small kinematics helpers on the MuJoCo model: tcp pose, top-down orientations, numerical IK.

Used for the home pose, the scripted-grasp tests and ground-truth outcomes (not a motion planner).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from .model_builder import BuiltModel


def quat_wxyz_from_mat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def mat_from_quat_wxyz(q) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(q, dtype=float))
    return R.reshape(3, 3)


def rotation_about(axis, angle: float) -> np.ndarray:
    """The rotation by ``angle`` (rad, right-handed) about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def top_down_rotation(yaw: float) -> np.ndarray:
    """tcp orientation pointing straight down (tcp z = -Z) with tcp x along (cos yaw, sin yaw, 0):
    the fingers then close along the horizontal direction perpendicular to yaw."""
    x = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def tcp_pose(bm: BuiltModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    return data.xpos[bm.tcp_body].copy(), data.xmat[bm.tcp_body].reshape(3, 3).copy()


def solve_ik(bm: BuiltModel, pos, rot, q0, iters: int = 200, tol: float = 1e-6) -> tuple[np.ndarray, float]:
    """Arm joint angles putting the tcp at (pos, rot), from the seed q0, inside the joint limits.
    Returns (q, residual) where residual = position error (m) + orientation error (rad)."""
    m = bm.model
    d = mujoco.MjData(m)
    q = np.array(q0, dtype=float)
    lo = np.array([bm.urdf.joints[n].lower for n in bm.joint_names[:6]])
    hi = np.array([bm.urdf.joints[n].upper for n in bm.joint_names[:6]])
    pos = np.asarray(pos, dtype=float)
    rot = np.asarray(rot, dtype=float)
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    err = np.zeros(6)
    res = math.inf
    for _ in range(iters):
        d.qpos[bm.arm_qadr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        p, R = d.xpos[bm.tcp_body], d.xmat[bm.tcp_body].reshape(3, 3)
        err[:3] = pos - p
        # orientation error as a rotation vector (world frame)
        Rerr = rot @ R.T
        qe = quat_wxyz_from_mat(Rerr)
        v = np.zeros(3)
        mujoco.mju_quat2Vel(v, qe, 1.0)
        err[3:] = v
        res = float(np.linalg.norm(err[:3]) + np.linalg.norm(err[3:]))
        if res < tol:
            break
        mujoco.mj_jacBody(m, d, jacp, jacr, bm.tcp_body)
        J = np.vstack([jacp[:, bm.arm_dofadr], jacr[:, bm.arm_dofadr]])
        lam = 1e-4
        dq = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(6), err)
        step = np.linalg.norm(dq)
        if step > 0.3:
            dq *= 0.3 / step
        q = np.clip(q + dq, lo, hi)
    return q, res
