"""JointTrajectory following without ROS: validation, timing and interpolation.

A trajectory is validated as a whole and either accepted or rejected with a reason (never
clipped). Accepted, it replaces the current one from the current setpoint: the first knot is the
setpoint at the moment of acceptance (or at the trajectory's start, if that lies in the future), the
given points follow at ``start + time_from_start``. Segments are cubic Hermite when every point
carries velocities, linear otherwise. Accelerations are ignored. After the last point the setpoint
holds the last position.

Besides the message-level checks (:func:`validate`), an arm trajectory can be checked against the
workspace (:func:`check_workspace`): the path the setpoint would follow, sampled through forward
kinematics, keeps the tool-centre point inside the workspace box and every moving link origin
above the table.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

VELOCITY_TOLERANCE = 1.05  # implied velocities may exceed the URDF limit by 5 %
POSITION_EPS = 1e-9
JUMP_TOLERANCE = 1e-3  # a point at time 0 may differ this much from the setpoint (rad or m)
MAX_START_DELAY = 60.0  # s: a later header.stamp is taken for a clock mix-up (wall vs sim time)
# The tool-centre point's workspace box in base_link, m: the primitive executor's defaults
# (nodes/primitive_executor/src/config.rs, `workspace_min` / `workspace_max`). z min keeps the
# fingertips (15 mm beyond the tcp) 2 mm above the table.
WORKSPACE_MIN = (-0.30, -0.60, 0.017)
WORKSPACE_MAX = (0.85, 0.60, 0.90)
TABLE_TOP_Z = 0.0  # m in base_link: no moving link origin may go below it
WORKSPACE_TOLERANCE = 1e-3  # m: the sampled path may leave the box (or dip below the table) this much
WORKSPACE_STEP = 0.005  # rad: the most any joint moves between two workspace samples


class TrajectoryError(ValueError):
    """The trajectory was rejected; the message says why."""


@dataclass(frozen=True)
class JointLimits:
    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    @classmethod
    def from_urdf(cls, urdf, names: Sequence[str]) -> "JointLimits":
        js = [urdf.joints[n] for n in names]
        return cls(tuple(names), np.array([j.lower for j in js]), np.array([j.upper for j in js]),
                   np.array([j.velocity for j in js]), np.array([j.effort for j in js]))


@dataclass
class TrajectoryPoint:
    time_from_start: float  # s
    positions: Sequence[float]
    velocities: Sequence[float] | None = None
    effort: Sequence[float] | None = None


@dataclass
class TrajectoryRequest:
    """The content of a trajectory_msgs/JointTrajectory. stamp = 0 means start on receipt."""
    joint_names: Sequence[str]
    points: Sequence[TrajectoryPoint]
    stamp: float = 0.0


@dataclass
class Spline:
    """Knots in absolute sim time; V is None for linear segments."""
    T: np.ndarray
    Q: np.ndarray
    V: np.ndarray | None
    E: np.ndarray | None = None  # per knot effort (the gripper's force limit), NaN = not given

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        T, Q = self.T, self.Q
        if t <= T[0]:
            return Q[0].copy(), np.zeros(Q.shape[1])
        if t >= T[-1]:
            return Q[-1].copy(), np.zeros(Q.shape[1])
        i = int(np.searchsorted(T, t, side="right") - 1)
        h = T[i + 1] - T[i]
        s = (t - T[i]) / h
        q0, q1 = Q[i], Q[i + 1]
        if self.V is None:
            return q0 + s * (q1 - q0), (q1 - q0) / h
        v0, v1 = self.V[i], self.V[i + 1]
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        q = h00 * q0 + h10 * h * v0 + h01 * q1 + h11 * h * v1
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        v = (d00 * q0 + d10 * h * v0 + d01 * q1 + d11 * h * v1) / h
        return q, v

    def effort_at(self, t: float) -> float | None:
        """The effort of the knot being approached at t (the last one after the end)."""
        if self.E is None:
            return None
        i = int(np.searchsorted(self.T, t, side="left"))
        for k in range(min(i, len(self.T) - 1), len(self.T)):
            if not math.isnan(self.E[k]):
                return float(self.E[k])
        for k in range(len(self.T) - 1, -1, -1):
            if not math.isnan(self.E[k]):
                return float(self.E[k])
        return None

    @property
    def end_time(self) -> float:
        return float(self.T[-1])


@dataclass(frozen=True)
class Workspace:
    """The box the tool-centre point must stay in, base_link, m (``lower`` < ``upper`` on each axis)."""
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def from_bounds(cls, lower=WORKSPACE_MIN, upper=WORKSPACE_MAX) -> "Workspace":
        """Raises ValueError, naming the parameter, unless both are 3 finite numbers and lower <
        upper on every axis."""
        vals = {}
        for name, v in (("workspace_min", lower), ("workspace_max", upper)):
            try:
                ok = len(v) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                         and math.isfinite(x) for x in v)
            except TypeError:
                ok = False
            if not ok:
                raise ValueError(f"{name} must be 3 finite numbers (x, y, z in m), got {v!r}")
            vals[name] = np.array([float(x) for x in v])
        lo, hi = vals["workspace_min"], vals["workspace_max"]
        if np.any(lo >= hi):
            raise ValueError(f"workspace_min {lo.tolist()} must be below workspace_max {hi.tolist()} on every axis")
        return cls(lo, hi)

    def outside(self, p, tol: float = 0.0) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.any(p < self.lower - tol) or np.any(p > self.upper + tol))


def check_workspace(spline: Spline, fk, workspace: Workspace, labels: Sequence[str] | None = None,
                    table_z: float = TABLE_TOP_Z, tol: float = WORKSPACE_TOLERANCE,
                    step: float = WORKSPACE_STEP) -> int:
    """Raise TrajectoryError unless the arm stays in the workspace along ``spline``.

    ``fk(q)`` returns ``(tcp, links)``: the tool-centre point's position and a dict link name ->
    origin position, both in base_link, for the arm joint angles ``q``. The tcp must stay inside
    ``workspace`` and every link origin at or above ``table_z``, both within ``tol``. The path is
    sampled from just after the first knot (where the arm is now) to the last: each segment at its
    end and in between so that no joint moves more than ``step`` from one sample to the next
    (cubic segments count their knot velocities, which may carry them beyond the end positions).
    ``labels[k]`` names knot k in the error. Returns the number of samples checked."""
    T, Q = spline.T, spline.Q
    if labels is None:
        labels = [f"knot {k}" for k in range(len(T))]
    n_checked = 0
    for k in range(1, len(T)):
        h = T[k] - T[k - 1]
        span = float(np.max(np.abs(Q[k] - Q[k - 1])))
        if spline.V is not None:
            span = max(span, float(np.max(np.abs(spline.V[k - 1]))) * h, float(np.max(np.abs(spline.V[k]))) * h)
        n = max(1, int(math.ceil(span / step)))
        for j in range(1, n + 1):
            t = T[k] if j == n else T[k - 1] + h * j / n
            q = Q[k] if j == n else spline.sample(t)[0]
            tcp, links = fk(q)
            n_checked += 1
            where = f"at {labels[k]}" if j == n else f"between {labels[k - 1]} and {labels[k]}"
            where += f" ({t - T[0]:.3f} s after the start)"
            if workspace.outside(tcp, tol):
                raise TrajectoryError(
                    f"{where}: the tool-centre point at ({tcp[0]:.3f}, {tcp[1]:.3f}, {tcp[2]:.3f}) m leaves the "
                    f"workspace box {np.round(workspace.lower, 3).tolist()}..{np.round(workspace.upper, 3).tolist()} m "
                    f"(tolerance {tol * 1000:.0f} mm)")
            for name, p in links.items():
                if p[2] < table_z - tol:
                    raise TrajectoryError(f"{where}: link {name} at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m is "
                                          f"below the table top (z = {table_z} m)")
    return n_checked


@dataclass
class Validated:
    """A request reordered to the limits' joint order."""
    stamp: float
    tfs: np.ndarray
    Q: np.ndarray
    V: np.ndarray | None
    E: np.ndarray | None


def validate(req: TrajectoryRequest, limits: JointLimits, clamp_effort: bool = False) -> Validated:
    """Message-level checks: joint names, sizes, finite numbers, increasing times, position,
    velocity and (implied, between consecutive points) speed limits."""
    names = list(req.joint_names)
    expected = list(limits.names)
    unknown = [n for n in names if n not in expected]
    if unknown:
        raise TrajectoryError(f"unknown joint name(s) {unknown}; this controller drives {expected}")
    if len(set(names)) != len(names):
        raise TrajectoryError(f"duplicate joint names in {names}")
    missing = [n for n in expected if n not in names]
    if missing:
        raise TrajectoryError(f"missing joint name(s) {missing}; all of {expected} are needed")
    if not req.points:
        raise TrajectoryError("no points")
    if not math.isfinite(req.stamp) or req.stamp < 0:
        raise TrajectoryError(f"bad header stamp {req.stamp}")
    order = [names.index(n) for n in expected]
    n = len(expected)
    tfs = np.array([p.time_from_start for p in req.points], dtype=float)
    if not np.all(np.isfinite(tfs)) or tfs[0] < 0:
        raise TrajectoryError(f"time_from_start must be finite and >= 0, got {tfs.tolist()}")
    if np.any(np.diff(tfs) <= 0):
        i = int(np.argmax(np.diff(tfs) <= 0))
        raise TrajectoryError(f"times are not increasing: point {i + 1} at {tfs[i + 1]:.4f} s follows "
                              f"point {i} at {tfs[i]:.4f} s")
    Q = np.zeros((len(req.points), n))
    has_v = [p.velocities is not None and len(p.velocities) > 0 for p in req.points]
    if any(has_v) and not all(has_v):
        raise TrajectoryError("velocities given for some points but not all")
    V = np.zeros((len(req.points), n)) if all(has_v) else None
    E = np.full((len(req.points), n), np.nan)
    for i, p in enumerate(req.points):
        if len(p.positions) != n:
            raise TrajectoryError(f"point {i}: {len(p.positions)} positions for {n} joints")
        Q[i] = np.asarray(p.positions, dtype=float)[order]
        if V is not None:
            if len(p.velocities) != n:
                raise TrajectoryError(f"point {i}: {len(p.velocities)} velocities for {n} joints")
            V[i] = np.asarray(p.velocities, dtype=float)[order]
        if p.effort is not None and len(p.effort) > 0:
            if len(p.effort) != n:
                raise TrajectoryError(f"point {i}: {len(p.effort)} efforts for {n} joints")
            E[i] = np.asarray(p.effort, dtype=float)[order]
    if not np.all(np.isfinite(Q)) or (V is not None and not np.all(np.isfinite(V))):
        raise TrajectoryError("positions and velocities must be finite")
    for i in range(len(Q)):
        bad = np.nonzero((Q[i] < limits.lower - POSITION_EPS) | (Q[i] > limits.upper + POSITION_EPS))[0]
        if bad.size:
            j = int(bad[0])
            raise TrajectoryError(f"point {i}: {expected[j]} = {Q[i, j]:.5f} outside the URDF limits "
                                  f"[{limits.lower[j]}, {limits.upper[j]}]")
        if V is not None:
            bad = np.nonzero(np.abs(V[i]) > VELOCITY_TOLERANCE * limits.velocity)[0]
            if bad.size:
                j = int(bad[0])
                raise TrajectoryError(f"point {i}: {expected[j]} velocity {V[i, j]:.4f} exceeds the URDF limit "
                                      f"{limits.velocity[j]}")
    for i in range(1, len(Q)):
        _check_speed(Q[i - 1], Q[i], tfs[i] - tfs[i - 1], limits, f"points {i - 1}->{i}")
    if np.all(np.isnan(E)):
        E = None
    elif clamp_effort:
        E = np.where(np.isnan(E), np.nan, np.clip(E, 0.0, limits.effort))
    return Validated(float(req.stamp), tfs, Q, V, E)


def _check_speed(q0, q1, dt, limits: JointLimits, where: str) -> None:
    v = np.abs(q1 - q0) / dt
    bad = np.nonzero(v > VELOCITY_TOLERANCE * limits.velocity)[0]
    if bad.size:
        j = int(bad[0])
        raise TrajectoryError(f"{where}: {limits.names[j]} moves {abs(q1[j] - q0[j]):.4f} in {dt:.4f} s = "
                              f"{v[j]:.4f}/s, over the URDF velocity limit {limits.velocity[j]} (+5 %)")


@dataclass
class TrajectoryFollower:
    """Holds the current setpoint trajectory of one controller."""
    limits: JointLimits
    initial: np.ndarray
    clamp_effort: bool = False
    spline: Spline = field(init=False)

    def __post_init__(self):
        self.hold(self.initial, 0.0)

    def hold(self, q, t: float) -> None:
        q = np.asarray(q, dtype=float)
        self.spline = Spline(np.array([t]), q[None, :].copy(), None)

    def setpoint(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.spline.sample(t)

    def effort(self, t: float) -> float | None:
        return self.spline.effort_at(t)

    def active(self, t: float) -> bool:
        return t < self.spline.end_time

    def accept(self, req: TrajectoryRequest, now: float, check=None) -> Spline:
        """Validate ``req`` against the limits and the current setpoint; on success it becomes the
        current trajectory. Raises TrajectoryError (and keeps the old one) otherwise.

        ``check(spline, labels)``, if given, sees the spline that would be followed (its knot 0 is
        the current setpoint, ``labels`` name the knots after the request's points) and raises
        TrajectoryError to refuse it (the workspace check)."""
        val = validate(req, self.limits, self.clamp_effort)
        start = val.stamp if val.stamp > 0 else now
        if start > now + MAX_START_DELAY:
            raise TrajectoryError(f"header.stamp {start:.3f} s is {start - now:.1f} s after the current sim time "
                                  f"{now:.3f} s (is the sender on sim time? stamp 0 starts at once)")
        t0 = max(start, now)
        q_cur, v_cur = self.setpoint(now)
        if start > now:
            v_cur = np.zeros_like(v_cur)
        abs_t = start + val.tfs
        keep = abs_t > t0 + 1e-9
        # a point exactly at the start must (nearly) equal the setpoint: a jump cannot be followed
        at_start = np.nonzero(~keep & (abs_t >= t0 - 1e-9))[0]
        for i in at_start:
            gap = np.abs(val.Q[i] - q_cur)
            if np.any(gap > JUMP_TOLERANCE):
                j = int(np.argmax(gap))
                raise TrajectoryError(f"point {i} is due at once (time_from_start {val.tfs[i]:.3f} s) but "
                                      f"{self.limits.names[j]} is {gap[j]:.4f} away from the current setpoint")
        if not np.any(keep):
            raise TrajectoryError("every point lies in the past (header.stamp + time_from_start <= now)")
        idx = np.nonzero(keep)[0]
        first = int(idx[0])
        _check_speed(q_cur, val.Q[first], abs_t[first] - t0, self.limits, f"setpoint->point {first}")
        T = np.concatenate([[t0], abs_t[idx]])
        Q = np.vstack([q_cur[None, :], val.Q[idx]])
        V = None if val.V is None else np.vstack([v_cur[None, :], val.V[idx]])
        E = None
        if val.E is not None:
            E = np.vstack([np.full((1, Q.shape[1]), np.nan), val.E[idx]])[:, 0]
        spline = Spline(T, Q, V, E)
        if check is not None:
            check(spline, ["the current setpoint"] + [f"point {i}" for i in idx])
        self.spline = spline
        return self.spline


def gripper_ctrl(q_cmd: float, force_limit: float, kp: float, closed_eps: float = 1e-3) -> float:
    """Actuator target for a finger opening command: a command at the closed end (<= closed_eps)
    is moved below the joint range so the fingers squeeze whatever they hold at the force limit
    (a position servo of gain kp would otherwise squeeze with only kp * width)."""
    if q_cmd <= closed_eps:
        return q_cmd - force_limit / kp
    return q_cmd
