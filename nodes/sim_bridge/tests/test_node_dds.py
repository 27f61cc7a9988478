"""The node over DDS: start it in a subprocess and talk to it with an rclpy client.

Runs only inside a network namespace whose only interface is lo (the project's rule for DDS), e.g.

    unshare -n bash -c 'ip link set lo up; ip link set lo multicast on;
        ip route add 224.0.0.0/4 dev lo; exec "$0" "$@"' python -m pytest tests
"""
import base64
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from conftest import OBJECTS_ROOT, PKG_ROOT, SCENES, URDF

pytestmark = [pytest.mark.dds]  # run inside a loopback-only namespace, else they fail (conftest.py)

DOMAIN = random.Random(os.getpid() ^ int(time.time())).randrange(20, 200)


def _env():
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", MUJOCO_GL="osmesa",
               PYTHONPATH=os.pathsep.join([str(PKG_ROOT), str(OBJECTS_ROOT), env.get("PYTHONPATH", "")]), PYTHONUNBUFFERED="1")
    return env


def _params_file(tmp: Path, **over) -> Path:
    p = {"urdf_path": str(URDF), "scene": str(SCENES / "knife_cake.yaml"), "frame_dir": str(tmp / "frames"),
         "camera_rate_hz": 15.0, "real_time_factor": 1.0}
    p.update(over)
    lines = ["sim_bridge:", "  ros__parameters:"] + [f"    {k}: {json.dumps(v)}" for k, v in p.items()]
    f = tmp / "params.yaml"
    f.write_text("\n".join(lines) + "\n")
    return f


def _start(tmp: Path, **over):
    log = open(tmp / "node.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "sim_bridge", "--ros-args", "-r", "__node:=sim_bridge",
                             "--params-file", str(_params_file(tmp, **over))],
                            cwd=str(tmp), env=_env(), stdout=log, stderr=subprocess.STDOUT)
    return proc, tmp / "node.log"


@pytest.fixture(scope="module")
def node(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("node")
    proc, log = _start(tmp, nice=5, cpu_idle=True)
    yield proc, log, tmp
    if proc.poll() is None:
        proc.kill()
        proc.wait()


@pytest.fixture(scope="module")
def client(node):
    import rclpy
    from rclpy.node import Node
    rclpy.init(domain_id=DOMAIN)
    n = Node("sim_bridge_test_client")
    yield n
    n.destroy_node()
    rclpy.shutdown()


def _spin_until(node, cond, timeout):
    import rclpy
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if cond():
            return True
    return False


def _call(node, srv_type, name, request, timeout=30.0):
    import rclpy
    cli = node.create_client(srv_type, name)
    assert cli.wait_for_service(timeout_sec=20.0), f"service {name} not available"
    fut = cli.call_async(request)
    rclpy.spin_until_future_complete(node, fut, timeout_sec=timeout)
    assert fut.done(), f"{name} did not answer"
    node.destroy_client(cli)
    return fut.result()


def _set_param(node, name, value):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    if isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    elif isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    res = _call(node, SetParameters, "/sim_bridge/set_parameters",
                SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    return res.results[0]


def test_node_publishes_and_serves(node, client):
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger
    from tf2_msgs.msg import TFMessage
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    proc, log, tmp = node
    got = {k: [] for k in ("clock", "js", "rgb", "depth", "rgb_info", "depth_info", "pose", "holding", "truth")}

    def keep(key, limit=400):
        def cb(m):
            if len(got[key]) < limit:
                got[key].append((time.monotonic(), m))
        return cb

    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.create_subscription(Clock, "/clock", keep("clock", 5000), rel)
    client.create_subscription(JointState, "/joint_states", keep("js", 5000), rel)
    client.create_subscription(Image, "/camera/color/image_raw", keep("rgb", 3), qos_profile_sensor_data)
    client.create_subscription(Image, "/camera/depth/image_raw", keep("depth", 3), qos_profile_sensor_data)
    client.create_subscription(CameraInfo, "/camera/color/camera_info", keep("rgb_info", 3), qos_profile_sensor_data)
    client.create_subscription(CameraInfo, "/camera/depth/camera_info", keep("depth_info", 3),
                               qos_profile_sensor_data)
    client.create_subscription(PoseStamped, "/camera/pose", keep("pose", 10), latched)
    client.create_subscription(Bool, "/sim/ground_truth/holding", keep("holding", 1000), rel)
    client.create_subscription(TFMessage, "/sim/ground_truth/tf", keep("truth", 100), rel)
    ok = _spin_until(client, lambda: all(len(v) >= 1 for v in got.values()) and len(got["rgb"]) >= 2
                     and len(got["depth"]) >= 2, 40.0)
    assert proc.poll() is None, log.read_text()
    assert ok, {k: len(v) for k, v in got.items()}
    # once up, no thread of the bridge (rclpy's, DDS's, physics, renderer) runs below its niceness 5
    # (Mesa starts some background queue threads at 19 itself)
    niceness = {int(open(f"/proc/{proc.pid}/task/{t}/stat").read().rsplit(")", 1)[1].split()[16])
                for t in os.listdir(f"/proc/{proc.pid}/task")}
    assert min(niceness) == 5, niceness
    # ... and none of them under the normal policy (cpu_idle: SCHED_IDLE; Mesa's queue threads put
    # themselves under SCHED_BATCH)
    policies = {t: os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{proc.pid}/task")}
    names = {t: open(f"/proc/{proc.pid}/task/{t}/comm").read().strip() for t in policies}
    assert set(policies.values()) <= {os.SCHED_IDLE, os.SCHED_BATCH}, {names[t]: p for t, p in policies.items()}
    assert policies[str(proc.pid)] == os.SCHED_IDLE

    # --- messages
    rgb = got["rgb"][-1][1]
    assert (rgb.width, rgb.height, rgb.encoding, rgb.step) == (640, 480, "rgb8", 1920)
    assert rgb.header.frame_id == "camera_optical_frame" and len(rgb.data) == 640 * 480 * 3
    depth = got["depth"][-1][1]
    assert (depth.width, depth.height, depth.encoding, depth.step) == (640, 480, "32FC1", 2560)
    d = np.frombuffer(bytes(depth.data), dtype="<f4").reshape(480, 640)
    assert 0.3 < d[d > 0].min() and d.max() < 5.0
    info = got["rgb_info"][-1][1]
    assert (info.width, info.height, info.distortion_model) == (640, 480, "plumb_bob")
    assert list(info.d) == [0.0] * 5
    assert info.k[2] == pytest.approx(319.5) and info.k[5] == pytest.approx(239.5)
    assert info.k[0] == pytest.approx(240 / np.tan(np.radians(29)))
    assert info.header.frame_id == "camera_optical_frame"
    pose = got["pose"][-1][1]
    assert pose.header.frame_id == "base_link"
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == pytest.approx((1.0, 0.0, 0.8))
    js = got["js"][-1][1]
    assert list(js.name) == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                             "wrist_2_joint", "wrist_3_joint", "left_finger_joint", "right_finger_joint"]
    assert len(js.position) == len(js.velocity) == len(js.effort) == 8
    assert got["holding"][-1][1].data is False
    # stamps are sim time, /clock moves forward
    clocks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, m in got["clock"]]
    assert all(b > a for a, b in zip(clocks, clocks[1:]))
    gaps = [b - a for a, b in zip(clocks, clocks[1:])]
    # /clock at least every 5 ms of sim time. A busy test reader may drop some (keep last 10), so
    # the publisher's cadence shows in the typical gap, not the largest.
    assert sorted(gaps)[len(gaps) // 2] <= 0.005 + 1e-6, gaps
    st = rgb.header.stamp
    # The image is stamped in sim time: within the span of /clock seen (a loaded machine may deliver
    # the newest image late, so not "close to the last clock").
    assert clocks[0] - 1.0 <= st.sec + st.nanosec * 1e-9 <= clocks[-1] + 1.0, (st, clocks[0], clocks[-1])

    # --- joint states at 100 Hz of sim time: read in their stamps, so a loaded machine (a slower
    # sim, a reader that drops some) does not change what is measured. The typical gap, as above.
    n_js = len(got["js"])
    _spin_until(client, lambda: len(got["js"]) - n_js >= 50, 10.0)
    js_t = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in got["js"][n_js:]]
    assert len(js_t) >= 50, f"{len(js_t)} joint states in 10 s"
    js_gaps = [b - a for a, b in zip(js_t, js_t[1:])]
    assert all(g > 0 for g in js_gaps), "joint state stamps do not move forward"
    assert sorted(js_gaps)[len(js_gaps) // 2] <= 0.010 + 1e-6, js_gaps

    # --- gripper command: close to 2 cm per finger
    pub_g = client.create_publisher(JointTrajectory, "/gripper_controller/joint_trajectory", rel)
    pub_a = client.create_publisher(JointTrajectory, "/arm_controller/joint_trajectory", rel)
    _spin_until(client, lambda: pub_g.get_subscription_count() > 0 and pub_a.get_subscription_count() > 0, 10.0)
    gt = JointTrajectory(joint_names=["left_finger_joint"])
    gt.points = [JointTrajectoryPoint(positions=[0.02], effort=[15.0])]
    gt.points[0].time_from_start.nanosec = 500_000_000
    pub_g.publish(gt)
    # an arm trajectory with an unknown joint is rejected and ignored
    bad = JointTrajectory(joint_names=["shoulder_pan_joint", "nope"])
    bad.points = [JointTrajectoryPoint(positions=[0.1, 0.1])]
    bad.points[0].time_from_start.sec = 1
    pub_a.publish(bad)
    q_arm0 = list(got["js"][-1][1].position[:6])
    # Both fingers reach the opening (the mimic finger follows through an equality constraint, a
    # little behind the driven one).
    assert _spin_until(client, lambda: all(abs(got["js"][-1][1].position[k] - 0.02) < 1e-3 for k in (6, 7)),
                       10.0), got["js"][-1][1].position
    assert got["js"][-1][1].position[:6] == pytest.approx(q_arm0, abs=1e-4)
    assert _spin_until(client, lambda: "arm trajectory rejected: unknown joint" in log.read_text(), 5.0)

    # --- trial outcome
    res = _call(client, Trigger, "/sim_bridge/trial_outcome", Trigger.Request())
    assert res.success
    out = json.loads(res.message)
    assert set(out["objects"]) == {"knife_1", "block_1", "bottle_1", "cake_1"}
    k = out["objects"]["knife_1"]
    assert k["type"] == "knife" and len(k["quaternion"]) == 4 and len(k["pose_in_tcp"]) == 7
    assert abs(k["lift_height"]) < 0.005 and out["lifted"] == []
    assert out["sim_time"] > 0 and isinstance(out["contacts"], list)
    assert set(out["finger_contacts"]) == {"left_finger_link", "right_finger_link"}
    # the same objects' poses as ground truth on their own topic (not /tf), in base_link
    truth = got["truth"][-1][1].transforms
    assert {t.child_frame_id for t in truth} == {f"ground_truth/{o}" for o in out["objects"]}
    assert all(t.header.frame_id == "base_link" for t in truth)
    knife = next(t.transform.translation for t in truth if t.child_frame_id == "ground_truth/knife_1")
    assert (knife.x, knife.y, knife.z) == pytest.approx(k["position"], abs=1e-3)
    assert any(c["geom1"] == "table/top" or c["geom2"] == "table/top" for c in out["contacts"])

    # --- part labels: the image of the parts in view, as the judge reads it
    res = _call(client, Trigger, "/sim_bridge/part_labels", Trigger.Request())
    assert res.success, res.message
    pl = json.loads(res.message)
    labels = np.frombuffer(zlib.decompress(base64.b64decode(pl["labels"])), dtype="<u2")
    labels = labels.reshape(pl["height"], pl["width"])
    seen = {pl["legend"][k - 1] for k in np.unique(labels) if k}
    assert {"knife_1/grasp", "knife_1/cut", "cake_1/target"} <= seen, seen

    # --- save_frame
    res = _call(client, Trigger, "/sim_bridge/save_frame", Trigger.Request())
    assert res.success, res.message
    paths = json.loads(res.message)
    assert len(paths) == 2 and all(Path(p).is_file() for p in paths)

    # --- periodic frames
    assert _set_param(client, "frame_dir", str(tmp / "periodic")).successful
    assert _set_param(client, "save_frames_every_s", 0.2).successful
    assert not _set_param(client, "camera_width", 10).successful  # start-up only
    assert _spin_until(client, lambda: len(list((tmp / "periodic").glob("rgb_*.png"))) >= 2, 10.0)
    assert _set_param(client, "save_frames_every_s", 0.0).successful
    assert list((tmp / "periodic").glob("depth_*.png"))

    # --- reset: a bad scene is refused and the old one keeps running; a good one replaces it
    bad_scene = tmp / "bad.yaml"
    bad_scene.write_text("objects:\n  - {id: x_1, type: spork, xyz: [0.4, 0.0, 0.0]}\n")
    assert _set_param(client, "scene", str(bad_scene)).successful
    res = _call(client, Trigger, "/sim_bridge/reset_scene", Trigger.Request())
    assert not res.success and "spork" in res.message and str(bad_scene) in res.message
    n_pose = len(got["pose"])
    assert _set_param(client, "scene", str(SCENES / "pick_block.yaml")).successful
    assert _set_param(client, "seed", 3).successful
    res = _call(client, Trigger, "/sim_bridge/reset_scene", Trigger.Request())
    assert res.success, res.message
    out = json.loads(_call(client, Trigger, "/sim_bridge/trial_outcome", Trigger.Request()).message)
    assert set(out["objects"]) == {"block_1"}
    assert _spin_until(client, lambda: len(got["pose"]) > n_pose, 10.0)
    # the arm is home and the fingers open again
    assert _spin_until(client, lambda: abs(got["js"][-1][1].position[6] - 0.045) < 1e-3, 5.0)

    # --- clean exit on SIGINT, with the real-time factor logged on the way
    _spin_until(client, lambda: "real-time factor" in log.read_text(), 8.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=15) == 0, log.read_text()
    text = log.read_text()
    rtfs = [float(x) for x in re.findall(r"real-time factor ([0-9.]+)", text)]
    # logged as a positive number; how close to 1 it stays is measured by `scripts/bench.sh`,
    # not asserted here (a loaded machine runs slower)
    assert rtfs and min(rtfs) > 0.0, text
    print("real-time factors logged:", rtfs)


def test_startup_fails_on_a_bad_nice(tmp_path):
    proc, log = _start(tmp_path, nice=25)
    assert proc.wait(timeout=60) == 2
    assert "parameter nice must be an integer in [0, 19], got 25" in log.read_text()


def test_startup_fails_on_a_bad_camera_rate_or_real_time_factor(tmp_path):
    for name, value, reason in [("camera_rate_hz", 0.0, "camera_rate_hz must be a float in (0, 120]"),
                                ("real_time_factor", -1.0, "real_time_factor must be a float >= 0")]:
        (tmp_path / name).mkdir()
        proc, log = _start(tmp_path / name, **{name: value})
        assert proc.wait(timeout=60) == 2, log.read_text()
        assert reason in log.read_text(), log.read_text()


def test_startup_fails_on_a_missing_urdf(tmp_path):
    proc, log = _start(tmp_path, urdf_path=str(tmp_path / "missing.urdf"))
    assert proc.wait(timeout=30) != 0
    assert "missing.urdf" in log.read_text() and "not found" in log.read_text()


def test_startup_fails_on_an_unknown_object_type(tmp_path):
    scene = tmp_path / "s.yaml"
    scene.write_text("objects:\n  - {id: thing_1, type: teapot, xyz: [0.4, 0.0, 0.0]}\n")
    proc, log = _start(tmp_path, scene=str(scene))
    assert proc.wait(timeout=30) != 0
    assert "unknown object type 'teapot'" in log.read_text()
