"""Scripted motions on a :class:`Simulator` without ROS: straight tcp moves through IK waypoints and
gripper open/close. For tests and demos; not the project's motion planner."""
from __future__ import annotations

import math

import numpy as np

from . import kinematics
from .model_builder import ARM_JOINTS, FINGER_JOINT
from .sim import Simulator
from .trajectory import TrajectoryPoint, TrajectoryRequest


def top_down_grasp_rotation(sim: Simulator, pos, yaw: float) -> np.ndarray:
    """Of the two equivalent top-down orientations at ``pos`` (yaw and yaw + pi: the gripper is
    symmetric) the one whose IK solution turns wrist_3 least from the current setpoint."""
    q_now = np.asarray(sim.arm.setpoint(sim.time)[0])
    best = None
    for y in (yaw, yaw + math.pi):
        R = kinematics.top_down_rotation(y)
        q, res = kinematics.solve_ik(sim.bm, pos, R, q_now)
        cost = (res > 1e-4) * 100.0 + float(np.sum(np.abs(q - q_now)))
        if best is None or cost < best[0]:
            best = (cost, R)
    return best[1]


def tcp_line(sim: Simulator, pos, R, duration: float, n: int = 10, start_q=None):
    """Joint waypoints for a straight tcp line from the current tcp position to ``pos`` with the
    orientation ``R`` (reached at the end; orientation interpolated linearly in the IK target)."""
    p0, R0 = sim.tcp_pose()
    q = np.asarray(sim.arm.setpoint(sim.time)[0] if start_q is None else start_q, dtype=float)
    pts = []
    for i in range(1, n + 1):
        s = i / n
        p = (1 - s) * p0 + s * np.asarray(pos, dtype=float)
        # orientation: slerp-free approximation good for small changes, exact at the end
        Ri = R if s == 1 else _interp_rot(R0, R, s)
        q, res = kinematics.solve_ik(sim.bm, p, Ri, q)
        if res > 1e-3:
            raise RuntimeError(f"IK failed at waypoint {i}/{n} for {p} (residual {res:.4f})")
        pts.append(TrajectoryPoint(duration * s, q.tolist()))
    return TrajectoryRequest(list(ARM_JOINTS), pts)


def _interp_rot(R0, R1, s):
    q0 = kinematics.quat_wxyz_from_mat(R0)
    q1 = kinematics.quat_wxyz_from_mat(R1)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    q = (1 - s) * q0 + s * q1
    q /= np.linalg.norm(q)
    return kinematics.mat_from_quat_wxyz(q)


def move_tcp(sim: Simulator, pos, R, duration: float, n: int = 10, settle: float = 0.2) -> None:
    sim.command_arm(tcp_line(sim, pos, R, duration, n))
    sim.step_for(duration + settle)


def turn_tcp(sim: Simulator, pivot, axis, angle: float, duration: float, n: int = 30,
             settle: float = 0.2) -> None:
    """Turns the tcp by ``angle`` (rad, right-handed) about the line through ``pivot`` along
    ``axis``, on the arc about it: a held tool turned about an edge resting on a surface."""
    p0, R0 = sim.tcp_pose()
    pivot = np.asarray(pivot, dtype=float)
    q = np.asarray(sim.arm.setpoint(sim.time)[0], dtype=float)
    pts = []
    for i in range(1, n + 1):
        s = i / n
        Rr = kinematics.rotation_about(axis, angle * s)
        q, res = kinematics.solve_ik(sim.bm, pivot + Rr @ (p0 - pivot), Rr @ R0, q)
        if res > 1e-3:
            raise RuntimeError(f"IK failed at waypoint {i}/{n} of the turn (residual {res:.4f})")
        pts.append(TrajectoryPoint(duration * s, q.tolist()))
    sim.command_arm(TrajectoryRequest(list(ARM_JOINTS), pts))
    sim.step_for(duration + settle)


def gripper(sim: Simulator, opening_per_finger: float, duration: float = 0.6, effort: float | None = None,
            settle: float = 0.3) -> None:
    eff = None if effort is None else [effort]
    sim.command_gripper(TrajectoryRequest([FINGER_JOINT], [TrajectoryPoint(duration, [opening_per_finger],
                                                                           effort=eff)]))
    sim.step_for(duration + settle)
