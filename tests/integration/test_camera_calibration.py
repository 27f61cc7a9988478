"""The cell finds where its camera really is (camera_calibrator): with the sim's camera off by
`cell_sim.yaml`'s extrinsic error, which no node is told, the calibrated pose on
`/camera_calibrator/camera_pose` and the camera in `/tf_static` agree with where the sim renders
from; a calibrator that cannot place the camera leaves perception answering nothing, saying why."""
from __future__ import annotations

import math
import re

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped, TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from tf2_msgs.msg import TFMessage

from conftest import LAUNCH_DIR
from test_tool_use import publish_task

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CAMERA = "camera_optical_frame"


def quat_matrix(w, x, y, z) -> np.ndarray:
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def pose_matrix(translation, rotation_wxyz) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_matrix(*rotation_wxyz)
    m[:3, 3] = translation
    return m


def of_transform(t) -> np.ndarray:
    r = t.rotation
    return pose_matrix([t.translation.x, t.translation.y, t.translation.z], [r.w, r.x, r.y, r.z])


def launch_error() -> np.ndarray:
    """cell_sim.yaml's default camera_extrinsic_error as a motion in the optical frame (x y z,
    then roll pitch yaw composed Rz Ry Rx, as the sim bridge applies it)."""
    doc = yaml.safe_load((LAUNCH_DIR / "cell_sim.yaml").read_text())
    x, y, z, roll, pitch, yaw = yaml.safe_load(doc["arguments"]["camera_extrinsic_error"]["default"])

    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = np.eye(3)
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        return m

    m = np.eye(4)
    m[:3, :3] = rot(2, yaw) @ rot(1, pitch) @ rot(0, roll)
    m[:3, 3] = [x, y, z]
    return m


def workspace_disagreement_mm(a: np.ndarray, b: np.ndarray) -> float:
    """The largest distance between where camera poses a and b put what b sees of the workspace."""
    worst = 0.0
    for x in (0.2, 0.45, 0.7):
        for y in (-0.35, 0.0, 0.35):
            for z in (0.0, 0.1):
                p = np.array([x, y, z, 1.0])
                worst = max(worst, float(np.linalg.norm((a @ np.linalg.inv(b) @ p - p)[:3])))
    return worst * 1e3


def static_camera(msgs: list[TFMessage]) -> np.ndarray | None:
    """base_link -> camera_optical_frame by the newest /tf_static message, or None."""
    if not msgs:
        return None
    by_child = {t.child_frame_id: t for t in msgs[-1].transforms}
    chain, frame = [], CAMERA
    while frame in by_child:
        t = by_child[frame]
        chain.append(of_transform(t.transform))
        frame = t.header.frame_id
    if frame != "base_link":
        return None
    m = np.eye(4)
    for step in reversed(chain):
        m = m @ step
    return m


def test_the_cell_finds_where_the_camera_really_is_and_tf_shows_it(launch, client_for):
    l = launch("full_cell.yaml", "camera_model:=rgbd", "camera_pose:=calibrated")
    l.wait_up()
    c = client_for(l)
    calibrated: list[TransformStamped] = []
    statics: list[TFMessage] = []
    nominal: list[PoseStamped] = []
    c.node.create_subscription(TransformStamped, "/camera_calibrator/camera_pose", calibrated.append, LATCHED)
    c.node.create_subscription(TFMessage, "/tf_static", statics.append, LATCHED)
    c.node.create_subscription(PoseStamped, "/camera/pose", nominal.append, LATCHED)
    c.spin_until(lambda: calibrated and nominal, 60, "the calibrated camera pose and the URDF's")
    msg = calibrated[-1]
    assert msg.header.frame_id == "base_link" and msg.child_frame_id == CAMERA, msg
    found = of_transform(msg.transform)
    p, q = nominal[-1].pose.position, nominal[-1].pose.orientation
    urdf = pose_matrix([p.x, p.y, p.z], [q.w, q.x, q.y, q.z])
    truth = urdf @ launch_error()
    before, after = workspace_disagreement_mm(urdf, truth), workspace_disagreement_mm(found, truth)
    print(f"workspace off by {before:.1f} mm with the URDF's camera, {after:.2f} mm with the calibrated one")
    assert before > 5.0, before
    assert after < 1.5, after
    # /tf_static again, with the camera's mount moved: the viewers see the camera the nodes use
    c.spin_until(lambda: (m := static_camera(statics)) is not None and np.abs(m - found).max() < 1e-6, 30,
                 "/tf_static with the calibrated camera")
    l.wait_for(r"\[detector\].*camera `camera_optical_frame` calibrated", 30)
    l.wait_for(r"\[camera_calibrator\].*camera frames unsubscribed", 30)


def test_a_camera_that_cannot_be_placed_leaves_perception_answering_nothing_and_saying_why(
        launch, client_for, tmp_path):
    # perception.yaml with the calibrator told the table is 30 cm higher than it is: no frame places
    # the camera, and the nodes that wait for its pose must not fall back on the URDF's
    text = (LAUNCH_DIR / "perception.yaml").read_text().replace("$(dirname)", str(LAUNCH_DIR))
    head, sep, rest = text.partition("executable: camera_calibrator")
    rest = rest.replace('urdf_path: "$(arg urdf)"', 'urdf_path: "$(arg urdf)"\n      table_z: 0.3\n      attempts: 3', 1)
    (tmp_path / "perception.yaml").write_text(head + sep + rest)
    (tmp_path / "cell.yaml").write_text(yaml.safe_dump({
        "description": "the cell with a calibrator that cannot place the camera",
        "include": [
            {"file": str(LAUNCH_DIR / "cell_sim.yaml"),
             "arguments": {"scene": str(LAUNCH_DIR / "scenes/knife_cake.yaml"), "camera_pose": "calibrated"}},
            {"file": str(tmp_path / "perception.yaml"), "arguments": {"camera_pose": "calibrated"}},
        ]}))
    l = launch(tmp_path / "cell.yaml")
    c, status = publish_task(l, client_for, "cut cake")
    c.spin_until(lambda: status.failure(), 90, "the task to fail")
    text = status.text()
    assert "/camera_calibrator/camera_pose" in text and "detect" in text, text
    assert not status.find("grasp chosen", "done"), text
    out = l.output()
    assert re.search(r"\[camera_calibrator\].*registration needs at least \d+ depth points on the table", out), out[-3000:]
    assert "camera `camera_optical_frame` calibrated" not in out
