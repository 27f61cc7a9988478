"""The cell picks a known object at a grasp pose the test gives, lifts it 10 cm and holds it:
sim bridge and primitive executor started from launch_configs/cell_sim.yaml, the goal sent by a
real rclpy client, the result judged by the sim's ground truth."""
from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from conftest import LAUNCH_DIR

PICK_TOPIC = "/primitive_executor/pick_pose"
SCENES = LAUNCH_DIR / "scenes"


def top_down_grasp(x: float, y: float, z: float, yaw: float) -> PoseStamped:
    """tcp at (x, y, z) in base_link, approach axis pointing down, fingers closing across yaw."""
    msg = PoseStamped()
    msg.header.frame_id = "base_link"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, z
    # rpy (pi, 0, yaw): quaternion = qz(yaw) * qx(pi)
    msg.pose.orientation.x = math.cos(yaw / 2)
    msg.pose.orientation.y = math.sin(yaw / 2)
    msg.pose.orientation.z = 0.0
    msg.pose.orientation.w = 0.0
    return msg


class StatusLog:
    def __init__(self, client):
        self.items: list[DiagnosticStatus] = []
        client.node.create_subscription(DiagnosticStatus, "/affgrasp/status", self.items.append, 50)

    def find(self, stage: str, state: str):
        return next((s for s in self.items if self.value(s, "stage") == stage and self.value(s, "state") == state),
                    None)

    def failure(self):
        """The first status that ends a goal without success: failed, refused, or stopped (the
        held tool was lost during its primitive)."""
        return next((s for s in self.items if self.value(s, "state") in ("failed", "refused", "stopped")),
                    None)

    @staticmethod
    def value(s, key):
        return next((kv.value for kv in s.values if kv.key == key), None)

    def text(self):
        return "\n".join(s.message for s in self.items)


def send_goal(client, goal: PoseStamped):
    pub = client.node.create_publisher(PoseStamped, PICK_TOPIC, 10)
    client.wait_matched(pub, timeout=60)
    pub.publish(goal)
    return pub


def wait_for_robot(client):
    states: list[JointState] = []
    client.node.create_subscription(JointState, "/joint_states", states.append, 10)
    client.spin_until(lambda: states, 60, "/joint_states")
    return states


def test_pick_lift_and_hold_a_block(launch, client_for):
    l = launch("cell_sim.yaml", f"scene:={SCENES / 'pick_block.yaml'}")
    l.wait_up()
    c = client_for(l)
    wait_for_robot(c)
    status = StatusLog(c)
    before = c.trial_outcome()
    block = before["objects"]["block_1"]
    x, y, z = block["position"]
    # sim time as the statuses arrive: /clock read in the same spin as the status (a trial_outcome
    # call after it answers later by however long the call takes)
    clock = [0.0]
    c.node.create_subscription(Clock, "/clock", lambda m: clock.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9),
                               QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    at = {}

    def seen(stage, state):
        s = status.find(stage, state)
        if s is not None:
            at.setdefault(stage, clock[0])
        return s

    send_goal(c, top_down_grasp(x, y, z, 0.0))

    c.spin_until(lambda: seen("hold", "running") or status.failure(), 120, "the hold to start")
    assert status.failure() is None, status.text()
    start = c.trial_outcome()
    c.spin_until(lambda: seen("all stages", "done") or status.failure(), 60, "the pick to finish")
    assert status.failure() is None, status.text()
    end = c.trial_outcome()

    # Lifted 10 cm (the executor's lift_height), and held through the 2 s hold.
    assert end["lifted"] == ["block_1"], end["lifted"]
    assert end["holding"] == "block_1"
    lift = end["objects"]["block_1"]["lift_height"]
    assert 0.09 <= lift <= 0.11, f"lifted {lift:.4f} m"
    assert at["hold"] > 0.0 and at["all stages"] - at["hold"] >= 1.9, at
    p0, p1 = start["objects"]["block_1"]["pose_in_tcp"], end["objects"]["block_1"]["pose_in_tcp"]
    slip = math.dist(p0[:3], p1[:3])
    assert slip < 0.003, f"the block slipped {slip * 1000:.1f} mm in the gripper during the hold"
    # The fingers touch the block and nothing else.
    for finger, geoms in end["finger_contacts"].items():
        assert geoms and all(g.startswith("block_1/") for g in geoms), (finger, geoms)
