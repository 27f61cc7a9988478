"""The node's workspace parameters over DDS: validated at start-up, and used by the arm gate.

Runs only inside a loopback-only network namespace, as test_node_dds.py (whose helpers it uses).
"""
import math
import time

import numpy as np
import pytest

from conftest import URDF
from test_node_dds import DOMAIN, _spin_until, _start

pytestmark = [pytest.mark.dds]  # run inside a loopback-only namespace, else they fail (conftest.py)

NARROW_MIN = [-0.3, -0.6, 0.25]  # a box whose floor is 25 cm above the table (home's tcp is at 30 cm)
NARROW_MAX = [0.85, 0.6, 0.9]


@pytest.mark.parametrize("over, reason", [
    ({"workspace_min": [0.0, 0.0, 0.5], "workspace_max": [0.8, 0.6, 0.4]},
     "workspace_min [0.0, 0.0, 0.5] must be below workspace_max [0.8, 0.6, 0.4] on every axis"),
    ({"workspace_max": [0.85, 0.6]}, "workspace_max must be 3 finite numbers"),
])
def test_startup_fails_on_a_bad_workspace(tmp_path, over, reason):
    """A workspace whose min is not below its max, or with the wrong number of values, stops start-up
    (exit 2) with the reason in the log."""
    proc, log = _start(tmp_path, **over)
    assert proc.wait(timeout=60) == 2, log.read_text()
    assert reason in log.read_text(), log.read_text()


def _ik_down(xyz):
    from sim_bridge import kinematics
    from sim_bridge.model_builder import build_model
    from sim_bridge.sim import HOME_POSITIONS
    bm = build_model(str(URDF))
    q, res = kinematics.solve_ik(bm, xyz, kinematics.top_down_rotation(math.pi), np.array(HOME_POSITIONS))
    assert res < 1e-5, (xyz, res)
    return [float(v) for v in q]


def test_the_arm_gate_uses_the_workspace_parameters(tmp_path):
    """Started with a box whose floor is 25 cm up, the node refuses (and logs why) an arm trajectory
    to a tcp 20 cm above the table, which the default box would let through, and the arm stays
    home; a trajectory to 28 cm is followed."""
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    proc, log = _start(tmp_path, workspace_min=NARROW_MIN, workspace_max=NARROW_MAX)
    rclpy.init(domain_id=DOMAIN)
    client = Node("sim_bridge_workspace_test_client")
    try:
        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        states = []
        client.create_subscription(JointState, "/joint_states", states.append, rel)
        pub = client.create_publisher(JointTrajectory, "/arm_controller/joint_trajectory", rel)
        assert _spin_until(client, lambda: states and pub.get_subscription_count() > 0, 40.0), log.read_text()
        assert "arm trajectories keep the tool-centre point in [-0.3, -0.6, 0.25]" in log.read_text()
        home = list(states[-1].position[:6])

        def send(q):
            msg = JointTrajectory(joint_names=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                               "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"])
            msg.points = [JointTrajectoryPoint(positions=q)]
            msg.points[0].time_from_start.sec = 2
            pub.publish(msg)

        low, high = _ik_down((0.40, 0.0, 0.20)), _ik_down((0.40, 0.0, 0.28))
        send(low)
        assert _spin_until(client, lambda: "arm trajectory rejected" in log.read_text(), 10.0), log.read_text()
        text = log.read_text()
        assert "leaves the workspace box [-0.3, -0.6, 0.25]..[0.85, 0.6, 0.9] m" in text, text
        t0 = time.monotonic()
        _spin_until(client, lambda: time.monotonic() - t0 > 2.5, 3.0)
        assert list(states[-1].position[:6]) == pytest.approx(home, abs=2e-3)
        send(high)
        assert _spin_until(client, lambda: np.allclose(states[-1].position[:6], high, atol=3e-3), 15.0), \
            (list(states[-1].position[:6]), high)
        assert log.read_text().count("arm trajectory rejected") == 1, log.read_text()
    finally:
        client.destroy_node()
        rclpy.shutdown()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
