"""Perception replayed from a recorded scene, with no sim running: the kept bag
tests/data/scenes/knife_cake_clutter (camera, camera info, joint states and /clock of the
knife_cake_clutter scene, 1 s at 5 Hz) plays in a loop into detector -> gat_segmenter ->
grasp_proposer, and perception_probe runs the task runner's chain for "cut cake" several times in
two launches. The same recorded frame gives the same detections, the same choice and the same
grasps, bit for bit, in every run of either launch.

The same runs on tests/data/scenes/knife_cake_clutter_rgbd, the scene through the rgbd sensor
model (AFFGRASP_CAMERA_MODEL=rgbd: noise, holes, 16UC1 depth, 3 mm off the URDF).

The recorded frames themselves are not all identical: resting objects still move by a fraction
of a millimetre in the physics, a depth pixel on an object's edge flips between frames, and the
rgbd sensor's noise is drawn anew for each frame. So runs are compared frame by frame (the frame's
stamp says which one they used; the loop repeats the same stamps), and across frames the best
grasps must agree within a millimetre on the exact renders, and within 3 sigma of one depth
reading's noise at the grasp's range on the rgbd ones."""
from __future__ import annotations

import json
import os
import subprocess
from collections import defaultdict
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
import yaml
from PIL import Image as PILImage

from sim_bridge.rgbd_sensor import RgbdSensor

from conftest import REPO

SCENES = REPO / "tests" / "data" / "scenes"
BAG = SCENES / "knife_cake_clutter"
# the same scene through the rgbd sensor model (3 mm off, not told)
RGBD_BAG = SCENES / "knife_cake_clutter_rgbd"




def urdf_camera() -> np.ndarray:
    """Where the URDF mounts the camera in base_link (camera_mount_joint; the optical frame sits
    on it)."""
    joint = ElementTree.parse(REPO / "urdf" / "affgrasp_arm.urdf").find("joint[@name='camera_mount_joint']")
    assert joint.find("parent").get("link") == "base_link"
    return np.array([float(v) for v in joint.find("origin").get("xyz").split()])


def camera_fx(bag: Path) -> float:
    """The depth camera's focal length, px, from the bag's first CameraInfo."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        (info,) = [c for c in reader.connections if c.topic == "/camera/depth/camera_info"]
        _, _, raw = next(reader.messages(connections=[info]))
        return float(reader.deserialize(raw, info.msgtype).k[0])


def camera_frames(bag: Path) -> int:
    """The depth frames in `bag`, from its metadata."""
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    (topic,) = [t for t in meta["topics_with_message_count"]
                if t["topic_metadata"]["name"] == "/camera/depth/image_raw"]
    return topic["message_count"]


def probe(domain: int, out: Path, repeat: int) -> dict:
    cmd = [str(Path(os.environ["AFFGRASP_BIN_DIR"]) / "perception_probe"), "--ros-args",
           "-p", "task:=cut cake", "-p", f"repeat:={repeat}", "-p", f"output:={out}",
           "-p", "use_sim_time:=true"]
    p = subprocess.run(cmd, env=dict(os.environ, ROS_DOMAIN_ID=str(domain)), capture_output=True,
                       text=True, timeout=240)
    assert p.returncode == 0, p.stdout + p.stderr
    return json.loads(out.read_text())


def replay(launch, tmp_path: Path, name: str, repeat: int, bag: Path, camera_model: str) -> list[dict]:
    l = launch("replay_perception.yaml", f"bag:={bag}", f"camera_model:={camera_model}")
    l.wait_up()
    assert "sim_bridge" not in l.output(), "the replay must run without the sim"
    runs = probe(l.domain, tmp_path / f"{name}.json", repeat)["runs"]
    l.stop()
    return runs


def stamp(run) -> tuple[int, int]:
    s = run["frame"]["stamp"]
    return s["sec"], s["nanosec"]


@pytest.mark.parametrize("bag,camera_model", [(BAG, "ideal"), (RGBD_BAG, "rgbd")], ids=["ideal", "rgbd"])
def test_replayed_scene_gives_the_same_grasps_for_the_same_frame(launch, tmp_path, bag, camera_model):
    frames = camera_frames(bag)
    repeat = frames // 2 + 1  # two launches of it: some frame is used twice
    runs = (replay(launch, tmp_path, "first", repeat, bag, camera_model)
            + replay(launch, tmp_path, "second", repeat, bag, camera_model))
    assert all(r["ok"] for r in runs), runs
    assert len(runs) > frames

    first = runs[0]
    labels = {d["id"]: d["label"] for d in first["detections"]}
    assert len(first["detections"]) == 5, labels
    assert labels[first["target"]] == "cake", labels
    assert labels[first["chosen"]["object_id"]] == "knife", (labels, first["chosen"])
    assert first["grasps"] and all(g["object_id"] == first["chosen"]["object_id"] for g in first["grasps"])

    by_frame = defaultdict(list)
    for r in runs:
        by_frame[stamp(r)].append(r)
    assert len(by_frame) <= frames, sorted(by_frame)
    repeated = [rs for rs in by_frame.values() if len(rs) > 1]
    assert repeated, "no frame was used twice"
    for rs in by_frame.values():
        for r in rs[1:]:
            assert r["detections"] == rs[0]["detections"], stamp(r)
            assert r["chosen"] == rs[0]["chosen"], stamp(r)
            assert r["grasps"] == rs[0]["grasps"], f"frame {stamp(r)}: the grasps differ between runs"

    # across frames: the knife, and the best grasps as close as the frames' depth: within a
    # millimetre on exact renders (a resting object moves a fraction of one), within 3 sigma of
    # the rgbd sensor's depth noise at the grasp's range on its frames
    best = [np.array([r["grasps"][0]["pose"]["position"][k] for k in "xyz"]) for r in runs]
    tolerance = 1e-3
    if camera_model == "rgbd":
        fx = camera_fx(bag)
        camera = urdf_camera()
        tolerance = 3 * RgbdSensor(fx, np.random.default_rng(0)).depth_sigma(
            max(np.linalg.norm(b - camera) for b in best))
    for r in runs:
        labels = {d["id"]: d["label"] for d in r["detections"]}
        assert labels[r["chosen"]["object_id"]] == "knife", (labels, r["chosen"])
    spread = max(np.linalg.norm(b - best[0]) for b in best)
    print(f"{bag.name}: best grasps across frames within {spread * 1e3:.2f} mm "
          f"(tolerance {tolerance * 1e3:.2f} mm)")
    assert spread < tolerance, [b.tolist() for b in best]


def test_debug_overlay_draws_the_results_on_its_topic_and_into_a_png(launch, client_for, tmp_path):
    """The overlay node of the launch publishes /debug_overlay/image to a subscriber (bgr8, the
    camera frame's header), and `debug_overlay --once PATH`, started after the results were
    published, writes the next overlay that has detections as a PNG."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    l = launch("replay_perception.yaml", f"bag:={BAG}")
    l.wait_up()
    env = dict(os.environ, ROS_DOMAIN_ID=str(l.domain))
    png = tmp_path / "overlay.png"
    c = client_for(l)
    raw, overlays = {}, []

    def keep_raw(m):
        raw[(m.header.stamp.sec, m.header.stamp.nanosec)] = bytes(m.data)

    c.node.create_subscription(Image, "/camera/color/image_raw", keep_raw, qos_profile_sensor_data)
    c.node.create_subscription(Image, "/debug_overlay/image", overlays.append, qos_profile_sensor_data)
    c.spin_until(lambda: overlays, 60, "an overlay image")
    probe(l.domain, tmp_path / "probe.json", 1)  # detections, masks and grasps get published
    # the results are latched (transient local, depth 1): an overlay started after they were
    # published still gets the last of each, and draws them
    once = subprocess.Popen([str(Path(os.environ["AFFGRASP_BIN_DIR"]) / "debug_overlay"), "--once", str(png),
                             "--timeout", "120", "--ros-args", "-r", "__node:=overlay_once",
                             "-p", f"urdf_path:={REPO / 'urdf' / 'affgrasp_arm.urdf'}", "-p", "use_sim_time:=true"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    n = len(overlays)

    # each overlay is a camera frame's (its header), drawn over: most pixels are the frame's (the
    # colours in bgr order), and once the results have come, boxes, masks and grasps change some
    # thousands (overlays drawn before they came may still arrive first)
    def changed(m):
        frame = raw.get((m.header.stamp.sec, m.header.stamp.nanosec))
        if frame is None:
            return None
        o = np.frombuffer(bytes(m.data), np.uint8).reshape(480, 640, 3)[:, :, ::-1].astype(int)
        r = np.frombuffer(frame, np.uint8).reshape(480, 640, 3).astype(int)
        return int((np.abs(o - r).sum(axis=2) > 30).sum())

    drawn = c.spin_until(lambda: next((k for m in overlays[n:] if (k := changed(m)) and k > 1000), None),
                         60, "an overlay with the perception results drawn")
    assert drawn < 0.2 * 640 * 480, drawn
    assert once.wait(timeout=120) == 0, once.stdout.read()
    for m in overlays:
        assert (m.width, m.height, m.encoding, m.step) == (640, 480, "bgr8", 1920)
        assert m.header.frame_id == "camera_optical_frame"
        k = changed(m)
        assert k is None or k < 0.2 * 640 * 480, k
    with PILImage.open(png) as written:
        assert (written.format, written.size) == ("PNG", (640, 480))
        pixels = np.asarray(written.convert("RGB")).astype(int)
    # the PNG is a camera frame drawn over in the same way
    def changed_from(frame):
        r = np.frombuffer(frame, np.uint8).reshape(480, 640, 3).astype(int)
        return int((np.abs(pixels - r).sum(axis=2) > 30).sum())
    nearest = min(changed_from(f) for f in raw.values())
    assert 1000 < nearest < 0.2 * 640 * 480, nearest
    l.stop()
    # the overlay asked for its reader count only once a reader had matched (ros2-client logs an
    # ERROR for a publisher no reader has matched yet)
    assert "get_subscription_count" not in l.output(), l.output()
