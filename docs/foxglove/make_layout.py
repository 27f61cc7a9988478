"""Builds the cell's Foxglove layout with Foxglove's own layout API (`foxglove.layouts`, from the
foxglove-sdk package pinned in tests/bags/requirements.txt) and writes it twice:

  docs/foxglove/affgrasp_cell.sdk.json  the SDK's own layout format (`Layout.to_json()`: version 1,
                                        a tree of split containers and panels), what the SDK's
                                        embedded viewer takes
  docs/foxglove/affgrasp_cell.json      the same panels and configs in the app's layout-file format
                                        (configById + a binary split tree), what the Foxglove app's
                                        "Layouts -> Import from file..." reads and "Export..." writes

The panel configs are the SDK's serialisation, unchanged, in both files; only the arrangement is
re-expressed (`app_layout`). Run:
    python docs/foxglove/make_layout.py            # rewrite both files
    python docs/foxglove/make_layout.py --check    # exit 1 if either file is not what this makes
    python docs/foxglove/make_layout.py --urdf-file "$PWD/urdf/affgrasp_arm.urdf" --out /tmp/l.json
                                                   # a copy whose kept-bag robot layer is switched on
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import foxglove.layouts as fl

HERE = Path(__file__).resolve().parent
APP_FILE = HERE / "affgrasp_cell.json"
SDK_FILE = HERE / "affgrasp_cell.sdk.json"

ROOT_FRAME = "base_link"
COLOR = "/camera/color/image_raw"
COLOR_INFO = "/camera/color/camera_info"
DEPTH = "/camera/depth/image_raw"
DEPTH_INFO = "/camera/depth/camera_info"
OVERLAY = "/debug_overlay/image"
MARKERS = "/debug_overlay/markers"
MARKER_NAMESPACES = ("detections", "labels", "parts", "grasps", "chosen_grasp", "task")
ROBOT_DESCRIPTION = "/robot_description"
JOINT_STATES = "/joint_states"
GROUND_TRUTH_TF = "/sim/ground_truth/tf"
CHOSEN_GRASP = "/primitive_executor/chosen_grasp"
STATUS = "/affgrasp/status"
TASK = "/affgrasp/task"
# Depth range the depth panel's colour map spans (m): the sim bridge's own depth PNG range
# (sim_bridge.frames.DEPTH_PNG_RANGE: the table is 0.65-1.3 m from the camera); the renderer uses it too.
DEPTH_RANGE_M = (0.6, 1.4)

# The app's panel type for each SDK panelType (the first part of a configById key, "3D!cell").
APP_PANEL_TYPE = {"ThreeDee": "3D", "Image": "Image", "RawMessages": "RawMessages"}


def image_panel(title: str, topic: str, info: str | None = None, markers: bool = False, **mode) -> fl.ImagePanel:
    """An Image panel; with `markers`, /debug_overlay/markers projected into it through `info` and TF."""
    topics = {MARKERS: fl.BaseRendererRosMarkerTopicSettings(visible=True)} if markers else None
    return fl.ImagePanel(title=title, config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=topic, calibration_topic=info, **mode), topics=topics))


def three_d_panel(urdf_file: str | None) -> fl.ThreeDeePanel:
    return fl.ThreeDeePanel(title=f"Cell in {ROOT_FRAME}: TF, robot, markers", config=fl.ThreeDeeConfig(
        follow_tf=ROOT_FRAME,
        follow_mode="follow-pose",
        camera_state=fl.ThreeDeeCameraState(perspective=True, distance=2.4, phi=55.0, theta_offset=-135.0,
                                            target_offset=(0.35, 0.0, 0.1)),
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(
            visible=True, show_label=True, label_size=0.04, axis_size=0.08)),
        layers={
            "grid": fl.BaseRendererGridLayerSettings(
                instance_id="grid", label=f"Grid ({ROOT_FRAME} x-y plane = table top, 10 cm)", visible=True,
                frame_id=ROOT_FRAME, size=2.0, divisions=20, position=(0.35, 0.0, 0.0)),
            # The kept bags have no /robot_description or /tf: this layer draws the robot from the
            # URDF file, posed by the bag's /joint_states (desktop app; an absolute path).
            "urdf-file": fl.BaseRendererUrdfLayerSettings(
                instance_id="urdf-file", visible=urdf_file is not None,
                label="Robot from urdf/affgrasp_arm.urdf at /joint_states (kept bags: set File path)",
                source_type="filePath", file_path=urdf_file, control_mode="jointStates",
                joint_states_topic=JOINT_STATES, display_mode="visual"),
        },
        topics={
            # the live cell: the URDF on /robot_description, posed by /tf and /tf_static
            ROBOT_DESCRIPTION: fl.BaseRendererUrdfTopicSettings(
                visible=True, label="Robot (/robot_description, posed by /tf)", control_mode="transforms",
                display_mode="visual"),
            MARKERS: fl.BaseRendererRosMarkerTopicSettings(visible=True, namespaces={
                ns: fl.BaseRendererRosMarkerNamespaceSettings(visible=True) for ns in MARKER_NAMESPACES}),
            CHOSEN_GRASP: fl.BaseRendererPoseTopicSettings(visible=True, type="axis", axis_scale=0.6),
            # the camera frustum from the colour CameraInfo (in camera_optical_frame)
            COLOR_INFO: fl.BaseRendererCameraTopicSettings(visible=True, distance=0.25, color="#ffd400ff"),
            COLOR: fl.BaseRendererImageTopicSettings(visible=False, camera_info_topic=COLOR_INFO, distance=0.25),
            DEPTH: fl.BaseRendererImageTopicSettings(visible=False, camera_info_topic=DEPTH_INFO,
                                                     render_mode="pointCloud"),
            # extra, off: the sim's ground-truth object frames (ground_truth/<id>)
            GROUND_TRUTH_TF: fl.BaseRendererBaseSettings(visible=False),
        },
    ))


def build(urdf_file: str | None = None) -> fl.Layout:
    cameras = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=1, content=image_panel(f"Camera colour ({COLOR})", COLOR, COLOR_INFO, markers=True)),
        fl.SplitItem(proportion=1, content=image_panel(f"Detections, masks, grasps ({OVERLAY})", OVERLAY)),
        fl.SplitItem(proportion=1, content=image_panel(
            f"Depth ({DEPTH}, {DEPTH_RANGE_M[0]}-{DEPTH_RANGE_M[1]} m)", DEPTH, DEPTH_INFO,
            color_mode="colormap", color_map="turbo", min_value=DEPTH_RANGE_M[0], max_value=DEPTH_RANGE_M[1])),
    ])
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=fl.RawMessagesPanel(
            title=f"Status ({STATUS})", config=fl.RawMessagesConfig(topic_path=STATUS, expansion="all"))),
        fl.SplitItem(proportion=1, content=fl.RawMessagesPanel(
            title=f"Task ({TASK})", config=fl.RawMessagesConfig(topic_path=f"{TASK}.data"))),
        fl.SplitItem(proportion=2, content=fl.RawMessagesPanel(
            title=f"Joint states ({JOINT_STATES})",
            config=fl.RawMessagesConfig(topic_path=f"{JOINT_STATES}.position", expansion="all"))),
    ])
    scene = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d_panel(urdf_file)),
        fl.SplitItem(proportion=1, content=side),
    ])
    return fl.Layout(content=fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=2, content=cameras),
        fl.SplitItem(proportion=3, content=scene),
    ]))


def sdk_layout(layout: fl.Layout) -> dict:
    """The SDK's own serialisation (None fields dropped), as a dict."""
    return json.loads(layout.to_json())


PANEL_IDS = {"Camera colour": "color", "Detections": "overlay", "Depth": "depth", "Cell in": "cell",
             "Status": "status", "Task": "task", "Joint states": "joints"}


def app_layout(sdk: dict) -> dict:
    """The app's layout file from the SDK's dict: each panel's config (with its title as
    foxglovePanelTitle) under configById["<app type>!<id>"], and the n-ary splits as the app's
    binary split tree ({first, second, direction, splitPercentage})."""
    config_by_id: dict[str, dict] = {}

    def node(c: dict):
        if c["type"] == "panel":
            short = next(v for k, v in PANEL_IDS.items() if c["title"].startswith(k))
            pid = f"{APP_PANEL_TYPE[c['panelType']]}!{short}"
            assert pid not in config_by_id, pid
            config_by_id[pid] = dict(c.get("config", {}), foxglovePanelTitle=c["title"])
            return pid
        assert c["type"] == "split", c["type"]
        return split(c["direction"], c["items"])

    def split(direction: str, items: list[dict]):
        if len(items) == 1:
            return node(items[0]["content"])
        total = sum(i["proportion"] for i in items)
        return {"first": node(items[0]["content"]), "second": split(direction, items[1:]),
                "direction": direction, "splitPercentage": round(100.0 * items[0]["proportion"] / total, 3)}

    tree = node(sdk["content"])
    return {"configById": config_by_id, "globalVariables": sdk.get("variables", {}), "userNodes": {},
            "playbackConfig": {"speed": 1}, "layout": tree}


def render(urdf_file: str | None = None) -> tuple[str, str]:
    """(app file text, SDK file text)."""
    sdk = sdk_layout(build(urdf_file))
    dump = lambda d: json.dumps(d, indent=2, sort_keys=False) + "\n"  # noqa: E731
    return dump(app_layout(sdk)), dump(sdk)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="compare with the checked-in files, write nothing")
    ap.add_argument("--urdf-file", help="absolute path of urdf/affgrasp_arm.urdf for the kept-bag robot layer")
    ap.add_argument("--out", type=Path, help="write only the app layout file, here")
    args = ap.parse_args(argv)
    app, sdk = render(args.urdf_file)
    if args.out:
        args.out.write_text(app)
        print(f"wrote {args.out}")
        return 0
    if args.check:
        stale = [p for p, text in ((APP_FILE, app), (SDK_FILE, sdk)) if not p.exists() or p.read_text() != text]
        for p in stale:
            print(f"{p} is not what make_layout.py makes: run python {Path(__file__).name}", file=sys.stderr)
        return 1 if stale else 0
    for p, text in ((APP_FILE, app), (SDK_FILE, sdk)):
        p.write_text(text)
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
