"""What RViz, Foxglove and tf2 read from the running cell, read here by a real rclpy client:
/robot_description is the URDF file, /tf_static and /tf compose to the same link poses as MuJoCo's
own forward kinematics of that URDF at the joint state of the same stamp, and after "cut cake"
the markers show the grasp the executor chose (its pose on /primitive_executor/chosen_grasp)."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped, TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from sim_bridge.model_builder import build_model
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from conftest import LAUNCH_DIR, REPO, launch_default
from test_pick import StatusLog

URDF = REPO / "urdf" / "affgrasp_arm.urdf"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def stamp_ns(h) -> int:
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def quat_mat(w, x, y, z) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def homogeneous(t) -> np.ndarray:
    m = np.eye(4)
    r, p = t.transform.rotation, t.transform.translation
    m[:3, :3] = quat_mat(r.w, r.x, r.y, r.z)
    m[:3, 3] = (p.x, p.y, p.z)
    return m


def compose(transforms, root: str) -> dict[str, np.ndarray]:
    """Every frame's pose in `root`, from parent->child transforms (as a tf2 buffer looks up)."""
    by_child = {t.child_frame_id: t for t in transforms}
    poses = {root: np.eye(4)}

    def pose(frame: str) -> np.ndarray:
        if frame not in poses:
            t = by_child[frame]
            poses[frame] = pose(t.header.frame_id) @ homogeneous(t)
        return poses[frame]

    for child in by_child:
        pose(child)
    return poses


def mujoco_link_poses(js: JointState) -> dict[str, np.ndarray]:
    """The world (= base_link) pose of every URDF link body in the sim's own model at `js`."""
    bm = build_model(str(URDF))
    m, d = bm.model, mujoco.MjData(bm.model)
    d.qpos[:] = m.qpos0
    for name, q in zip(js.name, js.position):
        d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)]] = q
    mujoco.mj_kinematics(m, d)
    out = {}
    for link, b in bm.link_bodies.items():
        h = np.eye(4)
        h[:3, :3] = d.xmat[b].reshape(3, 3)
        h[:3, 3] = d.xpos[b]
        out[link] = h
    return out


def test_tf_robot_description_and_markers_of_a_running_task(launch, client_for):
    l = launch("full_cell.yaml", f"scene:={LAUNCH_DIR / 'scenes' / 'knife_cake.yaml'}", "seed:=1")
    l.wait_up()
    c = client_for(l)
    n = c.node
    got = {"description": [], "static": [], "tf": [], "js": [], "markers": [], "chosen": [], "calibrated": []}
    n.create_subscription(String, "/robot_description", got["description"].append, LATCHED)
    n.create_subscription(TFMessage, "/tf_static", got["static"].append, LATCHED)
    n.create_subscription(TFMessage, "/tf", got["tf"].append, RELIABLE)
    n.create_subscription(JointState, "/joint_states", got["js"].append, RELIABLE)
    n.create_subscription(MarkerArray, "/debug_overlay/markers", got["markers"].append, LATCHED)
    n.create_subscription(PoseStamped, "/primitive_executor/chosen_grasp", got["chosen"].append, LATCHED)
    n.create_subscription(TransformStamped, "/camera_calibrator/camera_pose", got["calibrated"].append, LATCHED)
    c.spin_until(lambda: got["description"] and got["static"] and got["tf"], 60, "/robot_description, /tf_static, /tf")

    # robot_state_publisher's contract: the URDF as it is on disk; the fixed joints, once
    assert got["description"][-1].data == URDF.read_text()
    static = {t.child_frame_id: t.header.frame_id for t in got["static"][-1].transforms}
    assert static["camera_link"] == "base_link" and static["camera_optical_frame"] == "camera_link"
    assert static["tcp"] == "gripper_base_link"
    moving = {t.child_frame_id for t in got["tf"][-1].transforms}
    assert not moving & set(static), moving & set(static)

    status = StatusLog(c)
    pub = n.create_publisher(String, "/affgrasp/task", 10)
    c.wait_matched(pub)
    pub.publish(String(data="cut cake"))
    c.spin_until(lambda: status.find("grasp chosen", "done") or status.failure(), 150, "the grasp chosen")
    assert status.failure() is None, status.text()
    c.spin_until(lambda: got["chosen"], 10, "/primitive_executor/chosen_grasp")
    chosen = got["chosen"][-1]
    assert chosen.header.frame_id == "base_link"

    def chosen_marker():
        for a in reversed(got["markers"]):
            for mk in a.markers:
                if mk.ns == "chosen_grasp":
                    return a, mk
        return None

    array, mk = c.spin_until(chosen_marker, 10, "the chosen grasp on /debug_overlay/markers")
    p, q = mk.pose.position, mk.pose.orientation
    cp, cq = chosen.pose.position, chosen.pose.orientation
    assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == pytest.approx((cp.x, cp.y, cp.z, cq.x, cq.y, cq.z, cq.w), abs=1e-9)
    assert mk.header.frame_id == "base_link" and len(mk.points) >= 6
    spaces = {m.ns for m in array.markers}
    assert {"detections", "labels", "parts", "grasps", "task"} <= spaces, spaces
    assert any(m.ns == "labels" and "(target)" in m.text for m in array.markers)
    assert all(len(m.points) > 10 for m in array.markers if m.ns == "parts")

    # The arm away from home: /tf at a joint state's stamp composes to MuJoCo's FK within 1 mm.
    c.spin_until(lambda: status.find("lifted", "done") or status.failure(), 150, "the lift")
    assert status.failure() is None, status.text()
    got["tf"].clear()
    by_stamp = {}

    def paired():
        for js in got["js"][-300:]:
            by_stamp[stamp_ns(js.header)] = js
        for tf in got["tf"]:
            s = {stamp_ns(t.header) for t in tf.transforms}
            if len(s) == 1 and s <= by_stamp.keys():
                return tf, by_stamp[s.pop()]
        return None

    tf, js = c.spin_until(paired, 20, "a /tf message at a /joint_states stamp")
    poses = compose(list(got["static"][-1].transforms) + list(tf.transforms), "base_link")
    truth = mujoco_link_poses(js)
    assert len(truth) >= 10, sorted(truth)
    if launch_default("full_cell.yaml", "camera_pose") == "calibrated":
        # the camera is where camera_calibrator found it (test_camera_calibration.py checks that
        # against where the sim renders from), not on the URDF's mount that MuJoCo's body keeps
        assert got["calibrated"], "no pose on /camera_calibrator/camera_pose"
        pose = got["calibrated"][-1]
        assert pose.header.frame_id == "base_link" and pose.child_frame_id == "camera_optical_frame"
        assert np.allclose(poses["camera_optical_frame"], homogeneous(pose), atol=1e-6)
        for link in ("camera_link", "camera_optical_frame"):
            truth.pop(link)
    for link, want in truth.items():
        have = poses[link]
        err = np.linalg.norm(have[:3, 3] - want[:3, 3])
        angle = np.arccos(np.clip((np.trace(have[:3, :3].T @ want[:3, :3]) - 1) / 2, -1, 1))
        assert err < 1e-3 and angle < 1e-3, (link, err, angle)
    home = mujoco_link_poses(JointState(name=list(js.name), position=[0.0] * len(js.name)))
    assert np.linalg.norm(home["tcp"][:3, 3] - truth["tcp"][:3, 3]) > 0.05, "the arm had moved"
