"""The cell's Foxglove layout (docs/foxglove) and its render with the project's own tools: the layout
files are what make_layout.py makes with foxglove-sdk's layout API, they hold the panels the docs
describe, every topic they name is one the cell publishes, the kept scene bags' topics are among
those they display, the kept task bag (cut_cake) holds what fills every panel, and
tests/bags/render_view.py draws a kept bag into a PNG whose robot pane is not blank (and, for the
task bag, whose status, task and marker content is drawn). Files only, no DDS; like every bag test it
runs inside the namespace:
    scripts/netns.sh "$AFFGRASP_PYTHON" -m pytest -q -p no:cacheprovider tests/bags/test_foxglove_layout.py
"""
from __future__ import annotations

import functools
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs" / "foxglove"
APP_FILE = DOCS / "affgrasp_cell.json"
SDK_FILE = DOCS / "affgrasp_cell.sdk.json"
SCENES = REPO / "tests" / "data" / "scenes"
KEPT_BAGS = ("pick_block", "knife_cake_clutter", "cut_cake")
TASK_BAG = SCENES / "cut_cake"  # tests/bags/make_task_bag.sh: the whole cell doing "cut cake"
RENDERER = REPO / "tests" / "bags" / "render_view.py"
CHECKED_IN_PNG = DOCS / "knife_cake_clutter_view.png"
TASK_PNG = DOCS / "cut_cake_view.png"

sys.path.insert(0, str(Path(__file__).resolve().parent))
import render_view  # noqa: E402

# Every topic the running cell publishes that a viewer may show, with its type (launch_configs/
# cell_sim.yaml: sim_bridge, state_publisher, the perception nodes, debug_overlay, primitive_executor).
CELL_TOPICS = {
    "/robot_description": "std_msgs/msg/String",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/debug_overlay/markers": "visualization_msgs/msg/MarkerArray",
    "/debug_overlay/image": "sensor_msgs/msg/Image",
    "/camera/color/image_raw": "sensor_msgs/msg/Image",
    "/camera/depth/image_raw": "sensor_msgs/msg/Image",
    "/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
    "/joint_states": "sensor_msgs/msg/JointState",
    "/affgrasp/status": "diagnostic_msgs/msg/DiagnosticStatus",
    "/affgrasp/task": "std_msgs/msg/String",
    "/sim/ground_truth/tf": "tf2_msgs/msg/TFMessage",
    "/primitive_executor/chosen_grasp": "geometry_msgs/msg/PoseStamped",
    "/clock": "rosgraph_msgs/msg/Clock",
}
# Shown by no panel, on purpose: sim time drives playback, TF is read by the 3D panel itself.
NOT_DISPLAYED = {"/clock", "/tf", "/tf_static"}
TOPIC_KEYS = {"imageTopic", "calibrationTopic", "cameraInfoTopic", "jointStatesTopic", "topic", "topicPath"}


def load(path: Path) -> dict:
    return json.loads(path.read_text())


def topic_of(path: str) -> str:
    """The topic of a Foxglove message path ("/joint_states.position" -> "/joint_states")."""
    m = re.match(r"(/[^.\[{ ]*)", path)
    assert m, path
    return m.group(1)


def layout_topics(obj) -> set[str]:
    out: set[str] = set()

    def walk(o):
        if isinstance(o, dict):
            for k, v in o.items():
                if k in TOPIC_KEYS and isinstance(v, str):
                    out.add(topic_of(v))
                if k == "topics" and isinstance(v, dict):
                    out.update(topic_of(t) for t in v)
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)

    walk(obj)
    return out


def panels(app: dict, kind: str) -> dict[str, dict]:
    return {k: v for k, v in app["configById"].items() if k.split("!")[0] == kind}


def leaves(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert set(tree) == {"first", "second", "direction", "splitPercentage"}, tree
    assert tree["direction"] in ("row", "column") and 0 < tree["splitPercentage"] < 100
    return leaves(tree["first"]) + leaves(tree["second"])


def sdk_panels(content) -> list[dict]:
    if content["type"] == "panel":
        return [content]
    assert content["type"] == "split", content["type"]
    return [p for item in content["items"] for p in sdk_panels(item["content"])]


def bag_topics(name: str) -> dict[str, str]:
    meta = yaml.safe_load((SCENES / name / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["topic_metadata"]["type"] for t in meta["topics_with_message_count"]}


def test_the_layout_files_are_what_make_layout_makes():
    sys.path.insert(0, str(DOCS))
    import make_layout

    app, sdk = make_layout.render()
    assert APP_FILE.read_text() == app, "docs/foxglove/affgrasp_cell.json is stale: run docs/foxglove/make_layout.py"
    assert SDK_FILE.read_text() == sdk, "docs/foxglove/affgrasp_cell.sdk.json is stale: run make_layout.py"
    assert make_layout.DEPTH_RANGE_M == render_view.DEPTH_RANGE_M


def test_the_layout_has_the_camera_overlay_3d_and_status_panels():
    app = load(APP_FILE)
    assert set(app) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    # the split tree places every configured panel exactly once
    assert sorted(leaves(app["layout"])) == sorted(app["configById"])

    images = {c["imageMode"]["imageTopic"]: c for c in panels(app, "Image").values()}
    assert set(images) == {"/camera/color/image_raw", "/debug_overlay/image", "/camera/depth/image_raw"}
    assert images["/camera/color/image_raw"]["imageMode"]["calibrationTopic"] == "/camera/color/camera_info"
    depth = images["/camera/depth/image_raw"]["imageMode"]
    assert (depth["minValue"], depth["maxValue"]) == render_view.DEPTH_RANGE_M

    (three_d,) = panels(app, "3D").values()
    assert three_d["followTf"] == "base_link"
    assert three_d["scene"]["transforms"]["visible"] is True and three_d["scene"]["transforms"]["showLabel"] is True
    topics = three_d["topics"]
    markers = topics["/debug_overlay/markers"]
    assert markers["visible"] is True
    assert set(markers["namespaces"]) == {"detections", "labels", "parts", "grasps", "chosen_grasp", "task"}
    assert topics["/robot_description"]["visible"] is True
    assert topics["/robot_description"]["controlMode"] == "transforms"
    assert topics["/camera/color/camera_info"]["visible"] is True  # the frustum
    assert topics["/sim/ground_truth/tf"]["visible"] is False  # the extra, off
    urdf = three_d["layers"]["urdf-file"]  # the robot for the kept bags (no /tf, no URDF topic in them)
    assert urdf["layerId"] == "foxglove.Urdf" and urdf["controlMode"] == "jointStates"
    assert urdf["jointStatesTopic"] == "/joint_states"
    assert three_d["layers"]["grid"]["frameId"] == "base_link"

    raw = {topic_of(c["topicPath"]) for c in panels(app, "RawMessages").values()}
    assert raw == {"/affgrasp/status", "/affgrasp/task", "/joint_states"}
    assert all(c.get("foxglovePanelTitle") for c in app["configById"].values())

    # the SDK's file holds the same panels with the same configs
    sdk = load(SDK_FILE)
    assert sdk["version"] == 1
    by_title = {p["title"]: p for p in sdk_panels(sdk["content"])}
    assert {c["foxglovePanelTitle"]: {k: v for k, v in c.items() if k != "foxglovePanelTitle"}
            for c in app["configById"].values()} == {t: p["config"] for t, p in by_title.items()}
    app_types = {"3D": "ThreeDee", "Image": "Image", "RawMessages": "RawMessages"}
    assert sorted(app_types[k.split("!")[0]] for k in app["configById"]) == sorted(p["panelType"]
                                                                                    for p in by_title.values())


def test_every_topic_the_layout_names_is_one_the_cell_publishes():
    for path in (APP_FILE, SDK_FILE):
        named = layout_topics(load(path))
        assert named, path
        assert named <= set(CELL_TOPICS), f"{path.name} names {sorted(named - set(CELL_TOPICS))}"
        assert set(CELL_TOPICS) - NOT_DISPLAYED <= named, f"{path.name} shows no {set(CELL_TOPICS) - named}"


@pytest.mark.parametrize("bag", KEPT_BAGS)
def test_the_kept_bags_topics_are_ones_the_layout_displays(bag):
    topics = bag_topics(bag)
    assert {"/camera/color/image_raw", "/camera/depth/image_raw", "/joint_states"} <= set(topics)
    for topic, type_name in topics.items():
        assert CELL_TOPICS.get(topic) == type_name, (topic, type_name)
    shown = layout_topics(load(APP_FILE))
    assert set(topics) - NOT_DISPLAYED <= shown, sorted(set(topics) - NOT_DISPLAYED - shown)


def pane_pixels(img: Image.Image, name: str) -> np.ndarray:
    x0, y0, x1, y1 = render_view.PANES[name]
    return np.asarray(img.crop((x0 + 1, y0 + render_view.TITLE, x1 - 1, y1 - 1)).convert("RGB"))


def link_pixel_count(img: Image.Image) -> int:
    a = pane_pixels(img, "scene").reshape(-1, 3)
    palette = np.array(sorted(render_view.link_palette()), dtype=np.int32)
    code = lambda c: (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]  # noqa: E731
    return int(np.isin(code(a.astype(np.int32)), code(palette)).sum())


def test_the_renderer_draws_a_kept_bag_with_the_robot_in_it(tmp_path):
    out = tmp_path / "view.png"
    r = subprocess.run([sys.executable, str(RENDERER), str(SCENES / "knife_cake_clutter"), "--out", str(out),
                        "--at", "0.5"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 20_000 < out.stat().st_size < 300_000
    img = Image.open(out)
    assert img.size == (render_view.W, render_view.H)
    # the robot pane: its links (URDF visuals at the bag's joint state) cover thousands of pixels
    # in the link colours, and the pane is not one flat colour
    n = link_pixel_count(img)
    assert n > 3000, n
    assert len(np.unique(pane_pixels(img, "scene").reshape(-1, 3), axis=0)) > 20
    # the camera panes hold the bag's images, not the pane background
    for name in ("color", "depth"):
        a = pane_pixels(img, name).astype(float)
        assert a.std() > 20, (name, a.std())
    # the links follow /joint_states: the bag's bent arm holds the tcp low, a zeroed one straight up
    assert render_view.link_poses(zeroed_arm())["tcp"][2, 3] > 1.1


def zeroed_arm() -> SimpleNamespace:
    names = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
             "wrist_3_joint"]
    return SimpleNamespace(name=names, position=[0.0] * len(names))


@pytest.mark.parametrize("png", [CHECKED_IN_PNG, TASK_PNG], ids=lambda p: p.stem)
def test_the_checked_in_render_is_the_renderers_layout(png):
    img = Image.open(png)
    assert img.size == (render_view.W, render_view.H)
    assert png.stat().st_size < 300_000
    assert link_pixel_count(img) > 3000


@functools.lru_cache(maxsize=1)
def task_bag() -> tuple[int, dict]:
    return render_view.read_bag(TASK_BAG)


def test_the_kept_task_bag_fills_every_panel():
    _start, topics = task_bag()
    # every topic a panel shows, but the overlay image (not recorded) and the sim's ground truth (off)
    expected = set(CELL_TOPICS) - {"/debug_overlay/image", "/sim/ground_truth/tf"}
    assert expected <= {t for t, frames in topics.items() if frames}, sorted(expected - set(topics))

    # the robot from /robot_description: the URDF, as is
    (description,) = topics["/robot_description"]
    assert description.msg.data == render_view.URDF.read_text()

    # TF reaches every URDF link from base_link (child_frame_id -> header.frame_id)
    parent = {}
    for topic in ("/tf_static", "/tf"):
        for f in topics[topic]:
            for t in f.msg.transforms:
                assert parent.setdefault(t.child_frame_id, t.header.frame_id) == t.header.frame_id, t.child_frame_id
    links = [link.get("name") for link in ET.parse(render_view.URDF).getroot().findall("link")]
    assert len(links) > 10
    for link in links:
        chain = [link]
        while chain[-1] != "base_link":
            assert chain[-1] in parent, f"{link}: no transform to {chain[-1]}'s parent (chain {chain})"
            chain.append(parent[chain[-1]])
            assert len(chain) <= len(links), chain

    namespaces = {m.ns for f in topics["/debug_overlay/markers"] for m in f.msg.markers}
    assert {"detections", "parts", "grasps", "chosen_grasp", "task"} <= namespaces, namespaces
    assert [f.msg.data for f in topics["/affgrasp/task"]] == ["cut cake"]
    assert topics["/affgrasp/status"][-1].msg.message == "task: all stages: done"
    assert topics["/primitive_executor/chosen_grasp"][-1].msg.header.frame_id == "base_link"


def absent_look(name: str) -> np.ndarray:
    """A pane as absent() draws it (one line of text)."""
    img = Image.new("RGB", (render_view.W, render_view.H), render_view.BG)
    render_view.absent(img, name, "title", ["Not in the kept bags."])
    return pane_pixels(img, name)


def marker_pixel_count(img: Image.Image, markers: list) -> int:
    """Pixels of the 3D pane in the colours of the (non-text) markers."""
    a = pane_pixels(img, "scene").reshape(-1, 3).astype(np.int32)
    code = lambda c: (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]  # noqa: E731
    colours = {render_view.marker_rgb(m.color) for m in markers if m.type != render_view.TEXT_VIEW_FACING}
    return int(np.isin(code(a), code(np.array(sorted(colours), dtype=np.int32))).sum())


def test_the_renderer_fills_the_status_task_and_markers_of_the_task_bag():
    start, topics = task_bag()
    done = topics["/affgrasp/status"][-1]
    at = (done.log_ns - start) / 1e9 + 0.1  # after the task finished; the bag goes on to its last frame
    img, meta = render_view.render(TASK_BAG, at)
    assert meta["status"].message == "task: all stages: done"
    assert meta["task"] == "cut cake"
    assert meta["grasp"] is not None and meta["tf_check"]
    assert link_pixel_count(img) > 3000

    # status and task: drawn, not the absent() look (its background) and not empty
    for name, min_ink in (("status", 2000), ("task", 600)):
        a = pane_pixels(img, name)
        look = absent_look(name)
        colours, n = np.unique(look.reshape(-1, 3), axis=0, return_counts=True)
        absent_bg = colours[n.argmax()]
        assert (a == absent_bg).all(-1).mean() < 0.05, name
        ink = int((a != render_view.PANE_BG).any(-1).sum())
        assert ink > min_ink, (name, ink)

    # the 3D pane: the markers shown by then, in their own colours, among them the chosen grasp
    markers = meta["markers"]
    assert {"detections", "parts", "grasps", "chosen_grasp", "task"} <= {m.ns for m in markers}
    n = marker_pixel_count(img, markers)
    assert n > 2000, n
    chosen = [m for m in markers if m.ns == "chosen_grasp"]
    assert marker_pixel_count(img, chosen) > 30
    # a bag without markers has (almost) none of those colours there
    old, old_meta = render_view.render(SCENES / "knife_cake_clutter", 0.5)
    assert old_meta["markers"] is None and old_meta["status"] is None
    assert marker_pixel_count(old, markers) < 50
    assert (pane_pixels(old, "status") == absent_look("status")[0, 0]).all(-1).mean() > 0.5
