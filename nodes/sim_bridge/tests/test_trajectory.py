import math
import re

import mujoco
import numpy as np
import pytest

from conftest import REPO_ROOT, SCENES
from sim_bridge import kinematics
from sim_bridge.model_builder import ARM_JOINTS
from sim_bridge.scene import load_scene
from sim_bridge.sim import Simulator
from sim_bridge.trajectory import (WORKSPACE_MAX, WORKSPACE_MIN, JointLimits, TrajectoryError, TrajectoryFollower,
                                   TrajectoryPoint, TrajectoryRequest, Workspace, gripper_ctrl, validate)
from sim_bridge.urdf import load_urdf

HOME = np.array([0.0, -0.073, 1.9905, 0.0, 1.2241, 0.0])


@pytest.fixture
def limits(urdf_path):
    return JointLimits.from_urdf(load_urdf(urdf_path), ARM_JOINTS)


@pytest.fixture
def glimits(urdf_path):
    return JointLimits.from_urdf(load_urdf(urdf_path), ["left_finger_joint"])


def req(points, names=ARM_JOINTS, stamp=0.0):
    return TrajectoryRequest(list(names), [TrajectoryPoint(*p) for p in points], stamp)


def off(i, d):
    q = HOME.copy()
    q[i] += d
    return list(q)


@pytest.mark.parametrize("make, pattern", [
    (lambda: req([(1.0, list(HOME))], names=list(ARM_JOINTS[:5]) + ["elbow"]), "unknown joint"),
    (lambda: req([(1.0, list(HOME[:5]))], names=ARM_JOINTS[:5]), "missing joint"),
    (lambda: req([(1.0, off(1, 2.5))]), "outside the URDF limits"),
    (lambda: req([(1.0, off(0, 0.1)), (1.0, off(0, 0.2))]), "not increasing"),
    (lambda: req([(1.0, off(0, 0.1)), (0.5, off(0, 0.2))]), "not increasing"),
    (lambda: req([(1.0, off(0, 0.1)), (1.1, off(0, 0.5))]), "velocity limit"),
    (lambda: req([(1.0, off(0, 0.1), [3.0, 0, 0, 0, 0, 0])]), "velocity"),
    (lambda: req([]), "no points"),
    (lambda: req([(1.0, list(HOME) + [0.0])]), "positions for 6 joints"),
    (lambda: req([(1.0, off(0, float("nan")))]), "finite"),
])
def test_rejects_bad_trajectories(limits, make, pattern):
    with pytest.raises(TrajectoryError, match=pattern):
        validate(make(), limits)


def test_velocity_tolerance_is_5_percent(limits):
    # shoulder_pan limit 2.0 rad/s: 2.08 rad/s passes, 2.12 rad/s fails
    validate(req([(1.0, off(0, 0.1)), (1.1, off(0, 0.1 + 0.208))]), limits)
    with pytest.raises(TrajectoryError):
        validate(req([(1.0, off(0, 0.1)), (1.1, off(0, 0.1 + 0.212))]), limits)


def test_names_in_any_order_are_reordered(limits):
    names = list(reversed(ARM_JOINTS))
    q = off(0, 0.3)
    v = validate(req([(1.0, list(reversed(q)))], names=names), limits)
    np.testing.assert_allclose(v.Q[0], q)


def test_linear_interpolation_hits_the_waypoints(limits):
    f = TrajectoryFollower(limits, HOME)
    pts = [(0.5, off(0, 0.2)), (1.0, off(0, 0.3)), (2.0, off(2, -0.5))]
    f.accept(req(pts), now=10.0)
    for t, q in pts:
        np.testing.assert_allclose(f.setpoint(10.0 + t)[0], q, atol=1e-12)
    np.testing.assert_allclose(f.setpoint(10.25)[0], off(0, 0.1), atol=1e-12)  # halfway to the first point
    np.testing.assert_allclose(f.setpoint(10.25)[1][0], 0.4)
    np.testing.assert_allclose(f.setpoint(99.0)[0], pts[-1][1])  # holds the last point
    assert not f.active(99.0)


def test_cubic_interpolation_hits_waypoints_and_velocities(limits):
    f = TrajectoryFollower(limits, HOME)
    z = [0.0] * 6
    v1 = [0.5, 0, 0, 0, 0, 0]
    pts = [(1.0, off(0, 0.3), v1), (2.0, off(0, 0.6), z)]
    f.accept(req(pts), now=0.0)
    q, v = f.setpoint(1.0)
    np.testing.assert_allclose(q, off(0, 0.3), atol=1e-12)
    np.testing.assert_allclose(v, v1, atol=1e-9)
    q, v = f.setpoint(2.0 - 1e-9)
    np.testing.assert_allclose(q, off(0, 0.6), atol=1e-6)
    np.testing.assert_allclose(v, z, atol=1e-6)
    # smooth start from rest
    assert abs(f.setpoint(1e-6)[1][0]) < 1e-3


def test_new_trajectory_starts_from_the_current_setpoint(limits):
    f = TrajectoryFollower(limits, HOME)
    f.accept(req([(2.0, off(0, 1.0))]), now=0.0)
    mid = f.setpoint(1.0)[0]
    np.testing.assert_allclose(mid, off(0, 0.5))
    f.accept(req([(1.0, off(0, -0.5))]), now=1.0)
    np.testing.assert_allclose(f.setpoint(1.0)[0], mid)
    np.testing.assert_allclose(f.setpoint(2.0)[0], off(0, -0.5))
    # the segment from the setpoint is speed-checked too: 1 rad in 0.1 s is too fast
    with pytest.raises(TrajectoryError, match="setpoint->point 0"):
        f.accept(req([(0.1, off(0, 0.5))]), now=2.0)
    np.testing.assert_allclose(f.setpoint(2.5)[0], off(0, -0.5))  # the old one still holds


def test_header_stamp_sets_the_start(limits):
    f = TrajectoryFollower(limits, HOME)
    f.accept(req([(1.0, off(0, 0.5))], stamp=5.0), now=3.0)
    np.testing.assert_allclose(f.setpoint(4.0)[0], HOME)  # waits for its start
    np.testing.assert_allclose(f.setpoint(5.5)[0], off(0, 0.25))
    np.testing.assert_allclose(f.setpoint(6.0)[0], off(0, 0.5))
    # a point due at once must equal the setpoint
    with pytest.raises(TrajectoryError, match="due at once"):
        f.accept(req([(0.0, off(0, 0.3)), (1.0, off(0, 0.5))]), now=7.0)
    f.accept(req([(0.0, off(0, 0.5)), (1.0, off(0, 0.4))]), now=7.0)
    with pytest.raises(TrajectoryError, match="is the sender on sim time"):
        f.accept(req([(1.0, off(0, 0.5))], stamp=1.7e9), now=8.0)
    with pytest.raises(TrajectoryError, match="in the past"):
        f.accept(req([(1.0, off(0, 0.5))], stamp=1.0), now=10.0)


def test_gripper_effort_is_clamped_and_followed(glimits):
    f = TrajectoryFollower(glimits, np.array([0.045]), clamp_effort=True)
    f.accept(req([(0.5, [0.0], None, [100.0])], names=["left_finger_joint"]), now=0.0)
    assert f.effort(0.2) == pytest.approx(40.0)
    assert f.effort(5.0) == pytest.approx(40.0)
    with pytest.raises(TrajectoryError, match="outside the URDF limits"):
        f.accept(req([(1.0, [0.05])], names=["left_finger_joint"]), now=1.0)
    with pytest.raises(TrajectoryError, match="velocity limit"):
        f.accept(req([(0.1, [0.045])], names=["left_finger_joint"]), now=1.0)
    with pytest.raises(TrajectoryError, match="unknown joint"):
        f.accept(req([(1.0, [0.01])], names=["right_finger_joint"]), now=1.0)
    assert gripper_ctrl(0.0, 20.0, 1500.0) == pytest.approx(-20.0 / 1500.0)
    assert gripper_ctrl(0.02, 20.0, 1500.0) == pytest.approx(0.02)


# ---------------------------------------------------------------------------- the workspace check
# The sim's gate checks the workspace (issue 22): forward kinematics along the path an arm
# trajectory would follow keeps the tcp in the executor's workspace box and the links above the
# table. Every trajectory below passes the message-level checks (joint limits, speeds), so only
# the workspace can refuse it.



@pytest.fixture
def sim(urdf_path):
    return Simulator(urdf_path, load_scene(SCENES / "pick_block.yaml"))


def ik_down(sim, xyz):
    """Arm angles putting the tcp at xyz pointing straight down (IK from home, within the limits)."""
    q, res = kinematics.solve_ik(sim.bm, xyz, kinematics.top_down_rotation(math.pi), sim.home)
    assert res < 1e-5, (xyz, res)
    return q


def test_workspace_defaults_are_the_executors():
    """The sim's default box is the one the primitive executor's gate uses (read from its
    config.rs), so the two gates check the same workspace."""
    src = (REPO_ROOT / "nodes" / "primitive_executor" / "src" / "config.rs").read_text()

    def rust_default(fn):
        m = re.search(rf"fn {fn}\(\) -> \[f64; 3\] \{{\s*\[([^\]]+)\]", src)
        assert m, f"{fn} not found in config.rs"
        return tuple(float(v) for v in m.group(1).split(","))

    assert WORKSPACE_MIN == pytest.approx(rust_default("d_ws_min"), abs=0)
    assert WORKSPACE_MAX == pytest.approx(rust_default("d_ws_max"), abs=0)


@pytest.mark.parametrize("lo, hi, pattern", [
    ([float("nan"), 0.0, 0.0], [1.0, 1.0, 1.0], "workspace_min must be 3 finite numbers"),
    ([0.0, 0.0, 0.0], [1.0, float("inf"), 1.0], "workspace_max must be 3 finite numbers"),
    ([0.0, 0.0], [1.0, 1.0, 1.0], "workspace_min must be 3 finite numbers"),
    ([0.0, 0.0, 0.0], [1.0, True, 1.0], "workspace_max must be 3 finite numbers"),
    ([0.0, 0.0, 0.0], "abc", "workspace_max must be 3 finite numbers"),
    ([0.0, 0.5, 0.0], [1.0, 0.5, 1.0], r"workspace_min \[.*\] must be below workspace_max \[.*\] on every axis"),
    ([0.0, 0.0, 0.9], [1.0, 1.0, 0.1], r"workspace_min \[.*\] must be below workspace_max \[.*\] on every axis"),
])
def test_workspace_bounds_must_be_finite_and_ordered(lo, hi, pattern):
    """Bad workspace parameters are refused with the parameter's name (the node stops start-up)."""
    with pytest.raises(ValueError, match=pattern):
        Workspace.from_bounds(lo, hi)
    ws = Workspace.from_bounds()
    np.testing.assert_array_equal(ws.lower, WORKSPACE_MIN)
    np.testing.assert_array_equal(ws.upper, WORKSPACE_MAX)


TCP_REPORT = re.compile(r"the tool-centre point at \((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\) m leaves the workspace box")


@pytest.mark.parametrize("xyz, axis, side", [
    ((0.45, 0.0, -0.03), 2, "min"),   # below the table
    ((0.45, 0.0, 0.010), 2, "min"),   # above the table, below the box's z min (fingertips in the table)
    ((0.30, 0.65, 0.20), 1, "max"),   # beyond the box in +y
    ((-0.38, 0.20, 0.30), 0, "min"),  # behind the box in -x
])
def test_a_trajectory_whose_tcp_leaves_the_box_is_refused(sim, limits, xyz, axis, side):
    """A slow move, inside the joint limits, from home to a tcp below the table, below the box's z
    min, or beyond the box in y or x, is refused; the reason names the segment and a tcp position
    that is outside the box (by more than the 1 mm tolerance) on the expected side. The arm keeps
    holding where it was."""
    q = ik_down(sim, xyz)
    r = req([(3.0, list(q))])
    validate(r, limits)  # inside the joint and speed limits: only the workspace refuses it
    before = sim.arm.setpoint(sim.time + 1.0)[0]
    with pytest.raises(TrajectoryError, match="between the current setpoint and point 0") as e:
        sim.command_arm(r)
    tcp = np.array([float(v) for v in TCP_REPORT.search(str(e.value)).groups()])
    if side == "min":
        assert tcp[axis] < WORKSPACE_MIN[axis] - 1e-3 + 5e-4, str(e.value)
    else:
        assert tcp[axis] > WORKSPACE_MAX[axis] + 1e-3 - 5e-4, str(e.value)
    np.testing.assert_allclose(sim.arm.setpoint(sim.time + 1.0)[0], before)
    sim.step_for(0.5)
    np.testing.assert_allclose(sim.data.qpos[sim.bm.arm_qadr], sim.home, atol=2e-3)


def test_a_trajectory_inside_the_box_is_followed(sim):
    """A move through points inside the box, down to 3 mm above its z min, is accepted and followed."""
    pts = [(1.5, list(ik_down(sim, (0.45, 0.10, 0.15)))), (3.0, list(ik_down(sim, (0.45, 0.10, 0.020))))]
    sim.command_arm(req(pts))
    sim.step_for(3.3)
    np.testing.assert_allclose(sim.tcp_pose()[0], (0.45, 0.10, 0.020), atol=1.5e-3)


def test_the_failing_segment_is_named_among_good_ones(sim):
    """Of three points only the middle one is below the table: the refusal names the way into it
    (between points 0 and 1, after point 0's 1.5 s), not the good segments around it."""
    pts = [(1.5, list(ik_down(sim, (0.45, 0.0, 0.10)))), (2.5, list(ik_down(sim, (0.45, 0.0, -0.02)))),
           (3.5, list(ik_down(sim, (0.45, 0.0, 0.10))))]
    with pytest.raises(TrajectoryError, match=r"between point 0 and point 1 \((1\.[5-9]|2\.[0-4])\d* s after the start\)"):
        sim.command_arm(req(pts))
    # the same points without the dip pass
    sim.command_arm(req([pts[0], (2.5, list(ik_down(sim, (0.45, 0.0, 0.03)))), pts[2]]))


def test_the_path_between_points_is_checked(sim, limits):
    """Two cubic points at the same tcp 5 cm above the table, the first with a downward joint
    velocity: the spline between them dips below the table although both points are inside. It is
    refused as lying between the points."""
    q_a = ik_down(sim, (0.45, 0.0, 0.05))
    # the joint velocity that moves the tcp straight down at ~0.6 m/s (the arm Jacobian's z row)
    d = mujoco.MjData(sim.bm.model)
    jacp = np.zeros((3, sim.bm.model.nv))
    d.qpos[sim.bm.arm_qadr] = q_a
    mujoco.mj_kinematics(sim.bm.model, d)
    mujoco.mj_comPos(sim.bm.model, d)
    mujoco.mj_jacBody(sim.bm.model, d, jacp, None, sim.bm.tcp_body)
    J = jacp[:, sim.bm.arm_dofadr]
    v = np.linalg.lstsq(J, np.array([0.0, 0.0, -0.6]), rcond=None)[0]
    assert np.all(np.abs(v) < limits.velocity)
    z = [0.0] * 6
    r = req([(2.0, list(q_a), list(v)), (3.0, list(q_a), z)])
    validate(r, limits)
    # a Hermite segment from rest-position q_a with velocity v back to q_a dips 4/27 v h at s = 1/3
    with pytest.raises(TrajectoryError, match="between point 0 and point 1 .*tool-centre point at .* leaves"):
        sim.command_arm(r)
    # without the dip (no velocities: linear, straight from q_a to q_a) the same points pass
    sim.command_arm(req([(2.0, list(q_a)), (3.0, list(q_a))]))


def test_a_link_below_the_table_is_refused_even_with_the_tcp_inside(sim, limits):
    """The wrist folded down under the gripper, which points up: the tcp stays inside the box all
    the way from home (checked here, 1 cm clear), but wrist_2_link's origin ends 7 cm below the
    table top. The refusal names a link below the table, not the tcp."""
    q = np.array([0.2, 1.5, 2.2, -0.4, 2.0, 0.3])
    ws = Workspace.from_bounds()
    for s in np.linspace(0.0, 1.0, 101):
        tcp, _ = sim.arm_forward(sim.home + s * (q - sim.home))
        assert not ws.outside(tcp, -0.01), (s, tcp)
    _, links = sim.arm_forward(q)
    assert links["wrist_2_link"][2] < -0.05, links
    r = req([(4.0, list(q))])
    validate(r, limits)
    with pytest.raises(TrajectoryError, match=r"link (wrist_\d|gripper_base|\w+_finger)_link at \(.*\) m is below "
                                              r"the table top"):
        sim.command_arm(r)


def test_a_narrower_workspace_is_used(urdf_path):
    """The box comes from the Simulator's configuration: a tcp 20 cm above the table, inside the
    default box, is refused with a box whose z min is 25 cm (and home, at 30 cm, still inside)."""
    ws = Workspace.from_bounds([-0.3, -0.6, 0.25], [0.85, 0.6, 0.9])
    sim = Simulator(urdf_path, load_scene(SCENES / "pick_block.yaml"), workspace=ws)
    q = ik_down(sim, (0.40, 0.0, 0.20))
    with pytest.raises(TrajectoryError, match=r"leaves the workspace box \[-0\.3, -0\.6, 0\.25\]"):
        sim.command_arm(req([(2.0, list(q))]))
    sim.command_arm(req([(2.0, list(ik_down(sim, (0.40, 0.0, 0.28))))]))
    with pytest.raises(ValueError, match="home_positions put the tool-centre point"):
        Simulator(urdf_path, load_scene(SCENES / "pick_block.yaml"),
                  workspace=Workspace.from_bounds([-0.3, -0.6, 0.35], [0.85, 0.6, 0.9]))
