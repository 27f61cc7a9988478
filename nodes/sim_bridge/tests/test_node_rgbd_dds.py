"""The node with the RGB-D camera model on (camera_model: rgbd, as the cell's launch files run it):
depth arrives over DDS as a driver sends it, 16UC1 millimetres with holes, and the colour is not
the bare render. Runs inside a loopback-only network namespace, as test_node_dds.py."""
import time

import numpy as np
import pytest

import test_node_dds as base

pytestmark = [pytest.mark.dds]


def _one_frame(**params):
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    got: dict[str, Image] = {}
    ctx = rclpy.Context()
    rclpy.init(domain_id=base.DOMAIN, context=ctx)
    try:
        n = Node("rgbd_test_client", context=ctx)
        n.create_subscription(Image, "/camera/depth/image_raw", lambda m: got.setdefault("depth", m),
                              qos_profile_sensor_data)
        n.create_subscription(Image, "/camera/color/image_raw", lambda m: got.setdefault("rgb", m),
                              qos_profile_sensor_data)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(n)
        end = time.monotonic() + 120  # best effort: under load frames are lost, one pair is enough
        while time.monotonic() < end and len(got) < 2:
            ex.spin_once(timeout_sec=0.1)
        n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return got


def test_the_rgbd_camera_publishes_16uc1_millimetres_with_holes(tmp_path, monkeypatch):
    # Fast DDS's default socket buffers lose most 640x480 frames, best effort (shared/notes/dds.md,
    # "Large messages"); the node and this client both get 4 MB, as the launch files give them
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4MB")
    proc, log = base._start(tmp_path, camera_model="rgbd",
                            camera_extrinsic_error=[0.003, -0.002, 0.002, 0.004, -0.003, 0.002])
    try:
        got = _one_frame()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert set(got) == {"depth", "rgb"}, log.read_text()
    depth = got["depth"]
    assert (depth.width, depth.height, depth.encoding, depth.step, depth.is_bigendian) == (640, 480, "16UC1", 1280, 0)
    mm = np.frombuffer(bytes(depth.data), dtype="<u2").reshape(480, 640)
    holes = (mm == 0).mean()
    assert 0.005 < holes < 0.15, holes  # occlusion bands, edges, dark parts of the arm
    assert 600 < np.median(mm[mm > 0]) < 1500  # the table about a metre away, in millimetres
    rgb = np.frombuffer(bytes(got["rgb"].data), dtype=np.uint8).reshape(480, 640, 3).astype(np.int16)
    assert np.abs(np.diff(rgb[400:460, 50:150], axis=1)).mean() > 1.0  # sensor noise on the flat table


@pytest.mark.parametrize("params, needle", [
    ({"camera_model": "kinect"}, "camera_model must be one of ideal, rgbd, got 'kinect'"),
    ({"camera_extrinsic_error": [0.0, 0.0, 0.2, 0.0, 0.0, 0.0]}, "at most 0.05 m and 5 deg"),
    ({"camera_extrinsic_error": [0.0, 0.0, 0.0]}, "6 finite numbers"),
])
def test_startup_fails_on_a_bad_camera_model_or_extrinsic_error(tmp_path, params, needle):
    proc, log = base._start(tmp_path, **params)
    assert proc.wait(timeout=60) != 0
    assert needle in log.read_text(), log.read_text()
