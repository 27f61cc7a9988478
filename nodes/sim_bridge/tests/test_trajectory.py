import numpy as np
import pytest

from sim_bridge.model_builder import ARM_JOINTS
from sim_bridge.trajectory import (JointLimits, TrajectoryError, TrajectoryFollower, TrajectoryPoint,
                                   TrajectoryRequest, gripper_ctrl, validate)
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
