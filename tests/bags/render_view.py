"""One PNG of a kept scene bag laid out like the Foxglove layout (docs/foxglove/affgrasp_cell.json),
drawn with the project's own tools instead of the Foxglove app: the bag read with Foxglove's MCAP
reader and ros2msg decoder (`mcap`, `mcap_ros2`), the robot posed by MuJoCo's forward kinematics of
the URDF in the sim bridge's own model (`sim_bridge.model_builder.build_model` + `mj_kinematics`),
depth coloured by `sim_bridge.frames.colourise_depth`, everything drawn with PIL.

    python tests/bags/render_view.py tests/data/scenes/knife_cake_clutter \\
        --out docs/foxglove/knife_cake_clutter_view.png [--at SECONDS]
    python tests/bags/render_view.py tests/data/scenes/cut_cake --out docs/foxglove/cut_cake_view.png --at 22.88

--at: seconds from the bag's start; the view is the last colour frame logged by then (the first
if none), its depth frame, and the joint state nearest its stamp. The other topics are read as
logged by --at, where the bag has them (the task bag tests/data/scenes/cut_cake, recorded by
tests/bags/make_task_bag.sh, does):
  - Status: the last /affgrasp/status (name, level, message, the key/values);
  - Task: the last /affgrasp/task text;
  - 3D: the /debug_overlay/markers shown by then (every MarkerArray applied in order by (ns, id);
    DELETE removes one, DELETEALL clears the earlier ones), drawn in their colours, opaque: cubes as
    wire boxes, line lists, points, text; the last /primitive_executor/chosen_grasp as axes; and,
    as a check, how far /tf + /tf_static (the transform nearest the joint state's stamp, per frame)
    puts each link from the FK. Markers and poses go to base_link through the FK link poses; the
    view is then closer on the table, from higher up (TASK_VIEW), and leaves the camera out.
The robot is always the FK of /joint_states. Panes the bag has no data for (the older kept bags
pick_block and knife_cake_clutter carry the camera, joint states and clock only; no kept bag has
/debug_overlay/image) say so instead of being left out, so the arrangement stays the layout's.
"""
from __future__ import annotations

import argparse
import math
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

REPO = Path(__file__).resolve().parents[2]
URDF = REPO / "urdf" / "affgrasp_arm.urdf"
# the sim bridge package and the object library it imports (not installed: PYTHONPATH or these)
for _pkg in (REPO / "nodes" / "sim_bridge", REPO / "libs" / "affgrasp_objects"):
    if str(_pkg) not in sys.path:
        sys.path.append(str(_pkg))
ROOT_FRAME = "base_link"
# The depth panel's range in the layout (docs/foxglove/make_layout.py DEPTH_RANGE_M), metres: the
# sim bridge's own depth PNG range (sim_bridge.frames.DEPTH_PNG_RANGE, the table under the camera).
DEPTH_RANGE_M = (0.6, 1.4)
FRUSTUM_M = 0.25  # the layout's camera frustum length (CameraInfo topic `distance`)
TABLE_X, TABLE_Y = (-0.2, 0.9), (-0.6, 0.6)  # sim_bridge.model_builder TABLE_X / TABLE_Y

# Canvas: a header, then the layout's split: cameras row (colour | overlay | depth) over the
# scene row (3D | status / task / joint states), 2 : 3.
W, HEADER, TITLE = 1440, 34, 24
TOP_H, BOTTOM_H = 384, 576
H = HEADER + TOP_H + BOTTOM_H
IMG_W, IMG_H = W // 3, TOP_H - TITLE  # 480 x 360, the camera's 4:3
SCENE_W = W * 2 // 3
# pane name -> (x0, y0, x1, y1) of the whole pane (title bar included)
PANES = {
    "color": (0, HEADER, IMG_W, HEADER + TOP_H),
    "overlay": (IMG_W, HEADER, 2 * IMG_W, HEADER + TOP_H),
    "depth": (2 * IMG_W, HEADER, W, HEADER + TOP_H),
    "scene": (0, HEADER + TOP_H, SCENE_W, H),
    "status": (SCENE_W, HEADER + TOP_H, W, HEADER + TOP_H + 230),
    "task": (SCENE_W, HEADER + TOP_H + 230, W, HEADER + TOP_H + 345),
    "joints": (SCENE_W, HEADER + TOP_H + 345, W, H),
}

BG, PANE_BG, TITLE_BG, TITLE_FG = (24, 25, 30), (244, 245, 247), (45, 47, 54), (235, 236, 240)
TEXT, MUTED = (30, 32, 38), (105, 108, 118)
AXIS_RGB = ((220, 40, 40), (30, 160, 60), (40, 90, 230))  # x, y, z
FRUSTUM_RGB, FOOTPRINT_RGB, GRID_RGB = (230, 170, 0), (200, 120, 0), (208, 211, 218)
GRASP_AXIS_M = 0.06  # the chosen grasp pose's axes
# the 3D pane's view where there are markers: closer on the objects on the table, from higher up
TASK_VIEW = {"target": (0.40, 0.0, -0.2), "distance": 1.35, "elevation_deg": 55.0, "azimuth_deg": -70.0}
LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}  # diagnostic_msgs/DiagnosticStatus level
# visualization_msgs/Marker types and actions drawn here
CUBE, LINE_STRIP, LINE_LIST, POINTS, TEXT_VIEW_FACING = 1, 4, 5, 8, 9
DELETE, DELETEALL = 2, 3
SHADES = 8  # link faces are lit in this many levels: their colours are exactly link_palette()


def font(size: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=size)


# ---------------------------------------------------------------- the bag

@dataclass
class Frame:
    log_ns: int
    stamp_ns: int
    msg: object


def stamp_ns(h) -> int:
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def read_bag(bag: Path) -> tuple[int, dict[str, list[Frame]]]:
    """(start log time, topic -> frames) of every MCAP file of a rosbag2 directory."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag]
    if not files:
        raise SystemExit(f"{bag}: no .mcap file")
    out: dict[str, list[Frame]] = {}
    start = None
    for path in files:
        with open(path, "rb") as f:
            for _schema, channel, message, msg in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                start = message.log_time if start is None else min(start, message.log_time)
                h = getattr(msg, "header", None)
                out.setdefault(channel.topic, []).append(
                    Frame(message.log_time, stamp_ns(h) if h is not None else message.log_time, msg))
    return start, out


def pick(frames: list[Frame], log_ns: int) -> Frame:
    before = [f for f in frames if f.log_ns <= log_ns]
    return before[-1] if before else frames[0]


def nearest_stamp(frames: list[Frame], stamp: int) -> Frame:
    return min(frames, key=lambda f: abs(f.stamp_ns - stamp))


def latest(frames: list[Frame] | None, log_ns: int) -> Frame | None:
    """The last frame logged by `log_ns` (None if none: unlike pick(), no fallback to the first)."""
    before = [f for f in frames or [] if f.log_ns <= log_ns]
    return before[-1] if before else None


def markers_at(frames: list[Frame] | None, log_ns: int) -> list:
    """The markers shown at `log_ns`: every MarkerArray logged by then, applied in order by (ns, id).
    DELETE removes that marker; DELETEALL clears the earlier ones (of its namespace, if it names one)."""
    shown: dict[tuple[str, int], object] = {}
    for f in frames or []:
        if f.log_ns > log_ns:
            break
        for m in f.msg.markers:
            if m.action == DELETEALL:
                shown = {k: v for k, v in shown.items() if m.ns and k[0] != m.ns}
            elif m.action == DELETE:
                shown.pop((m.ns, m.id), None)
            else:
                shown[(m.ns, m.id)] = m
    return list(shown.values())


def quat_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    n = math.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_matrix(position, orientation) -> np.ndarray:
    """4x4 of a geometry_msgs Pose (position, orientation) or Transform (translation, rotation)."""
    t = np.eye(4)
    t[:3, :3] = quat_matrix(orientation)
    t[:3, 3] = (position.x, position.y, position.z)
    return t


def tf_poses(topics: dict[str, list[Frame]], stamp: int) -> dict[str, np.ndarray]:
    """Every frame's pose in base_link from /tf_static and, per child frame, the /tf transform
    stamped nearest `stamp` (child_frame_id -> header.frame_id); frames not reaching base_link are
    left out."""
    edges: dict[str, tuple[str, np.ndarray]] = {}
    for f in topics.get("/tf_static", []):
        for t in f.msg.transforms:
            edges[t.child_frame_id] = (t.header.frame_id, pose_matrix(t.transform.translation, t.transform.rotation))
    nearest: dict[str, tuple[int, object]] = {}
    for f in topics.get("/tf", []):
        for t in f.msg.transforms:
            d = abs(stamp_ns(t.header) - stamp)
            if t.child_frame_id not in nearest or d < nearest[t.child_frame_id][0]:
                nearest[t.child_frame_id] = (d, t)
    for child, (_d, t) in nearest.items():
        edges[child] = (t.header.frame_id, pose_matrix(t.transform.translation, t.transform.rotation))
    out = {ROOT_FRAME: np.eye(4)}

    def resolve(frame: str, seen: tuple[str, ...] = ()) -> np.ndarray | None:
        if frame in out:
            return out[frame]
        if frame not in edges or frame in seen:
            return None
        parent, m = edges[frame]
        p = resolve(parent, seen + (frame,))
        if p is not None:
            out[frame] = p @ m
        return out.get(frame)

    for frame in edges:
        resolve(frame)
    return out


def image_array(msg) -> np.ndarray:
    if msg.encoding in ("rgb8", "bgr8"):
        a = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)[:, :msg.width * 3]
        a = a.reshape(msg.height, msg.width, 3)
        return a[..., ::-1] if msg.encoding == "bgr8" else a
    if msg.encoding == "32FC1":
        a = np.frombuffer(bytes(msg.data), np.dtype("<f4") if not msg.is_bigendian else np.dtype(">f4"))
        return a.reshape(msg.height, msg.step // 4)[:, :msg.width]
    if msg.encoding in ("16UC1", "mono16"):  # millimetres, as a driver publishes depth (REP-118)
        a = np.frombuffer(bytes(msg.data), np.dtype("<u2") if not msg.is_bigendian else np.dtype(">u2"))
        return a.reshape(msg.height, msg.step // 2)[:, :msg.width].astype(np.float32) / 1000.0
    raise SystemExit(f"unsupported image encoding {msg.encoding}")


# ---------------------------------------------------------------- the robot

@dataclass
class Visual:
    link: str
    origin: np.ndarray  # 4x4 in the link frame
    shape: str  # box | cylinder
    size: tuple[float, ...]  # box: (x, y, z); cylinder: (radius, length)
    rgb: tuple[float, float, float]


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def urdf_visuals(urdf: Path) -> list[Visual]:
    root = ET.parse(urdf).getroot()
    materials = {m.get("name"): m.find("color") for m in root.findall("material")}
    out = []
    for link in root.findall("link"):
        for v in link.findall("visual"):
            o = v.find("origin")
            t = np.eye(4)
            if o is not None:
                t[:3, :3] = rpy_matrix(*map(float, (o.get("rpy") or "0 0 0").split()))
                t[:3, 3] = list(map(float, (o.get("xyz") or "0 0 0").split()))
            g = v.find("geometry")
            m = v.find("material")
            colour = m.find("color") if m is not None and m.find("color") is not None else \
                materials.get(m.get("name")) if m is not None else None
            rgb = tuple(map(float, colour.get("rgba").split()[:3])) if colour is not None else (0.6, 0.6, 0.6)
            if g.find("box") is not None:
                out.append(Visual(link.get("name"), t, "box",
                                  tuple(map(float, g.find("box").get("size").split())), rgb))
            elif g.find("cylinder") is not None:
                c = g.find("cylinder")
                out.append(Visual(link.get("name"), t, "cylinder",
                                  (float(c.get("radius")), float(c.get("length"))), rgb))
    return out


def link_poses(joint_state) -> dict[str, np.ndarray]:
    """Every URDF link's pose in base_link (= the sim's world) at `joint_state`: MuJoCo's forward
    kinematics of the sim bridge's own model of the URDF (as tests/integration/test_ros_tools.py)."""
    import mujoco
    from sim_bridge.model_builder import build_model

    bm = build_model(str(URDF))
    m, d = bm.model, mujoco.MjData(bm.model)
    d.qpos[:] = m.qpos0
    for name, q in zip(joint_state.name, joint_state.position):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            d.qpos[m.jnt_qposadr[j]] = q
    mujoco.mj_kinematics(m, d)
    out = {}
    for link, b in bm.link_bodies.items():
        h = np.eye(4)
        h[:3, :3] = d.xmat[b].reshape(3, 3)
        h[:3, 3] = d.xpos[b]
        out[link] = h
    return out


def shaded(rgb: tuple[float, float, float], level: int) -> tuple[int, int, int]:
    k = 0.45 + 0.55 * level / (SHADES - 1)
    return tuple(int(round(255 * min(1.0, c * k + 0.08))) for c in rgb)


def link_palette(urdf: Path = URDF) -> set[tuple[int, int, int]]:
    """Every colour a link face can be drawn in (the robot pane's test counts these pixels)."""
    return {shaded(v.rgb, lv) for v in urdf_visuals(urdf) for lv in range(SHADES)}


def solid_faces(v: Visual, pose: np.ndarray) -> list[np.ndarray]:
    """The faces (each an Nx3 array of base_link points, counter-clockwise seen from outside)."""
    t = pose @ v.origin
    if v.shape == "box":
        hx, hy, hz = (s / 2 for s in v.size)
        c = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        local = [c[list(q)] for q in quads]
    else:
        r, half, n = v.size[0], v.size[1] / 2, 20
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        ring = np.stack([r * np.cos(a), r * np.sin(a)], 1)
        bottom = np.column_stack([ring, np.full(n, -half)])
        top = np.column_stack([ring, np.full(n, half)])
        local = [np.array([bottom[i], bottom[(i + 1) % n], top[(i + 1) % n], top[i]]) for i in range(n)]
        local += [top, bottom[::-1]]
    return [(t[:3, :3] @ f.T).T + t[:3, 3] for f in local]


# ---------------------------------------------------------------- the 3D pane's camera

class View:
    """A perspective view of base_link from an orbit camera (like the layout's 3D camera state)."""

    def __init__(self, box, target=(0.32, 0.0, 0.2), distance=2.5, azimuth_deg=-58.0, elevation_deg=30.0,
                 focal_px=720.0):
        x0, y0, x1, y1 = box
        self.cx, self.cy, self.f = (x0 + x1) / 2, (y0 + y1) / 2 + 30, focal_px
        az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
        self.target = np.array(target)
        self.eye = self.target + distance * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                                                      math.sin(el)])
        fwd = self.target - self.eye
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        self.rot = np.stack([right, -up, fwd])  # world -> view (x right, y down, z forward)

    def depth(self, p) -> float:
        return float((self.rot @ (np.asarray(p) - self.eye))[2])

    def px(self, p) -> tuple[float, float]:
        v = self.rot @ (np.asarray(p, dtype=float) - self.eye)
        return self.cx + self.f * v[0] / v[2], self.cy + self.f * v[1] / v[2]

    def facing(self, face: np.ndarray) -> float:
        n = np.cross(face[1] - face[0], face[2] - face[0])
        n /= np.linalg.norm(n) + 1e-12
        return float(np.dot(n, self.eye - face.mean(0)))


LIGHT = np.array([0.35, -0.45, 0.82]) / np.linalg.norm([0.35, -0.45, 0.82])


def dashed(draw: ImageDraw.ImageDraw, a, b, fill, width=1, dash=7):
    (x0, y0), (x1, y1) = a, b
    n = max(1, int(math.hypot(x1 - x0, y1 - y0) / dash))
    for i in range(0, n, 2):
        draw.line([(x0 + (x1 - x0) * i / n, y0 + (y1 - y0) * i / n),
                   (x0 + (x1 - x0) * min(n, i + 1) / n, y0 + (y1 - y0) * min(n, i + 1) / n)], fill=fill, width=width)


def marker_rgb(color) -> tuple[int, int, int]:
    """The colour a marker is drawn in: its own (std_msgs/ColorRGBA), opaque (alpha ignored)."""
    return tuple(int(round(255 * min(1.0, max(0.0, c)))) for c in (color.r, color.g, color.b))


def marker_points(m, frame: np.ndarray) -> np.ndarray:
    """A marker's points (Nx3) in base_link: its points through its pose in its frame."""
    t = frame @ pose_matrix(m.pose.position, m.pose.orientation)
    pts = np.array([(p.x, p.y, p.z) for p in m.points], dtype=float).reshape(-1, 3)
    return (t[:3, :3] @ pts.T).T + t[:3, 3]


def draw_markers(draw: ImageDraw.ImageDraw, view: View, markers: list, poses: dict[str, np.ndarray]) -> int:
    """The markers over the scene in their own colours: cubes as wire boxes, line lists and strips,
    points, text. A marker in a frame that is not a URDF link is skipped. Returns how many were drawn."""
    drawn = 0
    texts = []
    for m in markers:
        frame = poses.get(m.header.frame_id or ROOT_FRAME)
        if frame is None:
            continue
        rgb = marker_rgb(m.color)
        if m.type == CUBE:
            t = frame @ pose_matrix(m.pose.position, m.pose.orientation)
            hx, hy, hz = m.scale.x / 2, m.scale.y / 2, m.scale.z / 2
            c = [t[:3, :3] @ (sx * hx, sy * hy, sz * hz) + t[:3, 3] for sx in (-1, 1) for sy in (-1, 1)
                 for sz in (-1, 1)]
            for i, j in ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6),
                         (3, 7)):
                draw.line([view.px(c[i]), view.px(c[j])], fill=rgb, width=2)
        elif m.type in (LINE_LIST, LINE_STRIP):
            pts = marker_points(m, frame)
            pairs = zip(pts[0::2], pts[1::2]) if m.type == LINE_LIST else zip(pts[:-1], pts[1:])
            for a, b in pairs:
                draw.line([view.px(a), view.px(b)], fill=rgb, width=3 if m.ns == "chosen_grasp" else 2)
        elif m.type == POINTS:
            for p in marker_points(m, frame):
                u, v = view.px(p)
                draw.rectangle([u - 1, v - 1, u + 1, v + 1], fill=rgb)
        elif m.type == TEXT_VIEW_FACING:
            texts.append((m, frame))
        else:
            continue
        drawn += 1
    for m, frame in texts:  # over the shapes
        p = (frame @ pose_matrix(m.pose.position, m.pose.orientation))[:3, 3]
        draw.text(view.px(p), m.text, font=font(15 if m.ns == "task" else 12), fill=marker_rgb(m.color),
                  anchor="md", stroke_width=2, stroke_fill=(40, 42, 48))
        drawn += 1
    return drawn


def draw_scene(img: Image.Image, poses: dict[str, np.ndarray], info, t_label: str, markers: list | None = None,
               grasp=None, tf_check: str | None = None) -> int:
    """The 3D pane; returns how many link faces were drawn. `markers` (the markers shown by then),
    `grasp` (the chosen grasp's PoseStamped) and `tf_check` (a line on /tf against the FK) are drawn
    where the bag has them; None: the bag has no such topic."""
    box = PANES["scene"]
    content = (box[0] + 1, box[1] + TITLE, box[2] - 1, box[3] - 1)
    scene = Image.new("RGB", img.size, PANE_BG)  # drawn whole, pasted clipped to the pane
    draw = ImageDraw.Draw(scene)
    extra = markers is not None or grasp is not None
    view = View(content, **TASK_VIEW) if extra else View(content)  # closer on the work area: the markers
    # table top outline and the 10 cm grid on base_link's x-y plane (the layout's Grid layer)
    for x in np.arange(-0.2, 0.9001, 0.1):
        draw.line([view.px((x, TABLE_Y[0], 0)), view.px((x, TABLE_Y[1], 0))], fill=GRID_RGB)
    for y in np.arange(-0.6, 0.6001, 0.1):
        draw.line([view.px((TABLE_X[0], y, 0)), view.px((TABLE_X[1], y, 0))], fill=GRID_RGB)
    corners = [(TABLE_X[0], TABLE_Y[0], 0), (TABLE_X[1], TABLE_Y[0], 0), (TABLE_X[1], TABLE_Y[1], 0),
               (TABLE_X[0], TABLE_Y[1], 0)]
    draw.line([view.px(c) for c in corners + corners[:1]], fill=(150, 154, 164), width=2)
    draw.text(view.px((TABLE_X[1], TABLE_Y[1] - 0.02, 0)), "table top (z = 0), grid 10 cm", font=font(13),
              fill=MUTED, anchor="ra")

    # camera footprint on the table: the image corners' rays from camera_optical_frame to z = 0
    cam = poses["camera_optical_frame"]
    k = np.array(info.k).reshape(3, 3)
    rays = [np.array([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], 1.0])
            for u, v in ((0, 0), (info.width, 0), (info.width, info.height), (0, info.height))]
    world_rays = [cam[:3, :3] @ r for r in rays]
    o = cam[:3, 3]
    foot = [o + d * (-o[2] / d[2]) for d in world_rays if d[2] < 0]
    if len(foot) == 4:
        for i in range(4):
            dashed(draw, view.px(foot[i]), view.px(foot[(i + 1) % 4]), FOOTPRINT_RGB, 2)

    # the robot: every link's visual faces, far to near, lit by one light
    faces = []
    for v in urdf_visuals(URDF):
        if v.link not in poses:
            continue
        for f in solid_faces(v, poses[v.link]):
            if view.facing(f) <= 0:
                continue
            n = np.cross(f[1] - f[0], f[2] - f[0])
            n /= np.linalg.norm(n) + 1e-12
            level = int(round((SHADES - 1) * (0.5 + 0.5 * float(np.dot(n, LIGHT)))))
            faces.append((view.depth(f.mean(0)), [view.px(p) for p in f], shaded(v.rgb, level)))
    for _d, poly, fill in sorted(faces, key=lambda t: -t[0]):
        draw.polygon(poly, fill=fill)
    if markers is not None:
        draw_markers(draw, view, markers, poses)

    # the frustum (camera_optical_frame + CameraInfo, FRUSTUM_M deep, as the layout's camera topic)
    near = [o + FRUSTUM_M * d for d in world_rays]
    for p in near:
        draw.line([view.px(o), view.px(p)], fill=FRUSTUM_RGB, width=2)
    draw.line([view.px(p) for p in near + near[:1]], fill=FRUSTUM_RGB, width=2)

    # frames: axes (x red, y green, z blue) and names
    labelled = {"base_link": (10, 12), "camera_link": (14, -30), "camera_optical_frame": (14, 8),
                "tcp": (14, -6), "gripper_base_link": (-14, -22)}
    for name, (dx, dy) in labelled.items():
        t = poses[name]
        size = 0.12 if name == "base_link" else 0.07
        p0 = view.px(t[:3, 3])
        for axis in range(3):
            draw.line([p0, view.px(t[:3, 3] + size * t[:3, axis])], fill=AXIS_RGB[axis], width=3)
        anchor = "la" if dx > 0 else "ra"
        draw.text((p0[0] + dx, p0[1] + dy), name, font=font(14), fill=TEXT, anchor=anchor,
                  stroke_width=3, stroke_fill=PANE_BG)
    grasp_frame = poses.get(grasp.header.frame_id or ROOT_FRAME) if grasp is not None else None
    if grasp_frame is not None:  # the chosen grasp pose, as the layout's PoseStamped topic: axes
        t = grasp_frame @ pose_matrix(grasp.pose.position, grasp.pose.orientation)
        p0 = view.px(t[:3, 3])
        for axis in range(3):
            draw.line([p0, view.px(t[:3, 3] + GRASP_AXIS_M * t[:3, axis])], fill=AXIS_RGB[axis], width=3)

    img.paste(scene.crop(content), content[:2])

    # legend (two lines more where the bag has markers or a chosen grasp)
    draw = ImageDraw.Draw(img)
    lx, ly = box[0] + 12, box[3] - (172 if extra else 128)
    draw.rectangle([lx - 6, ly - 6, lx + (660 if extra else 400), box[3] - 8], fill=(255, 255, 255),
                   outline=(200, 203, 210))
    f13 = font(13)
    for i, (c, s) in enumerate(zip(AXIS_RGB, ("x", "y", "z"))):
        draw.line([(lx + 22 * i, ly + 8), (lx + 22 * i + 14, ly + 8)], fill=c, width=3)
        draw.text((lx + 22 * i + 16, ly + 1), s, font=f13, fill=c)
    draw.text((lx + 72, ly + 1), "frame axes (REP-103: x fwd, y left, z up; optical z fwd)", font=f13, fill=TEXT)
    swatch = [shaded((0.75, 0.75, 0.78), 5), shaded((0.2, 0.2, 0.25), 5)]
    for i, c in enumerate(swatch):
        draw.rectangle([lx + 10 * i, ly + 22, lx + 10 * i + 9, ly + 34], fill=c)
    draw.text((lx + 26, ly + 21), f"links: URDF visuals, MuJoCo FK at /joint_states {t_label}", font=f13, fill=TEXT)
    draw.line([(lx, ly + 50), (lx + 20, ly + 50)], fill=FRUSTUM_RGB, width=2)
    draw.text((lx + 26, ly + 43), f"camera frustum: camera_optical_frame + CameraInfo, {FRUSTUM_M} m", font=f13,
              fill=TEXT)
    dashed(draw, (lx, ly + 72), (lx + 20, ly + 72), FOOTPRINT_RGB, 2, dash=5)
    draw.text((lx + 26, ly + 65), "what the camera sees of the table (image corners' rays to z = 0)",
              font=f13, fill=TEXT)
    if not extra:
        draw.text((lx, ly + 88), f"view: oblique, fixed frame {ROOT_FRAME}; no /tf, markers or URDF topic "
                  "in the bag", font=f13, fill=MUTED)
        return len(faces)
    # no colour swatches: the markers' colours are their own, and only the markers have them
    namespaces = ", ".join(dict.fromkeys(m.ns for m in markers or []))
    draw.text((lx, ly + 87), f"/debug_overlay/markers: {len(markers or [])} shown by then ({namespaces})",
              font=f13, fill=TEXT)
    for axis in range(3):
        draw.line([(lx + 7 * axis, ly + 116), (lx + 7 * axis + 5, ly + 108)], fill=AXIS_RGB[axis], width=2)
    draw.text((lx + 26, ly + 109), f"chosen grasp: /primitive_executor/chosen_grasp as axes, {GRASP_AXIS_M} m"
              if grasp is not None else "no /primitive_executor/chosen_grasp by then", font=f13, fill=TEXT)
    draw.text((lx, ly + 131), f"view: oblique, closer, fixed frame {ROOT_FRAME}; {tf_check or 'no /tf in the bag'}",
              font=f13, fill=MUTED)
    return len(faces)


# ---------------------------------------------------------------- panes

def pane(img: Image.Image, name: str, title: str, bg=PANE_BG) -> tuple[int, int, int, int]:
    x0, y0, x1, y1 = PANES[name]
    d = ImageDraw.Draw(img)
    d.rectangle([x0, y0, x1 - 1, y1 - 1], fill=bg)
    d.rectangle([x0, y0, x1 - 1, y0 + TITLE - 1], fill=TITLE_BG)
    d.text((x0 + 8, y0 + 4), title, font=font(14), fill=TITLE_FG)
    d.rectangle([x0, y0, x1 - 1, y1 - 1], outline=BG, width=1)
    return x0, y0 + TITLE, x1, y1


def paste_image(img: Image.Image, name: str, title: str, a: np.ndarray) -> tuple[int, int, float]:
    x0, y0, x1, y1 = pane(img, name, title)
    im = Image.fromarray(a).resize((x1 - x0, y1 - y0), Image.Resampling.LANCZOS)
    img.paste(im, (x0, y0))
    return x0, y0, (x1 - x0) / a.shape[1]


def absent(img: Image.Image, name: str, title: str, lines: list[str]):
    x0, y0, x1, y1 = pane(img, name, title, bg=(236, 237, 241))
    d = ImageDraw.Draw(img)
    y = y0 + 14
    for i, line in enumerate(lines):
        d.text((x0 + 14, y), line, font=font(15 if i == 0 else 13), fill=TEXT if i == 0 else MUTED)
        y += 24 if i == 0 else 19


def level_name(level) -> str:
    n = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
    return f"{n} ({LEVELS.get(n, '?')})"


def draw_status(img: Image.Image, status: Frame | None, count: int, start: int):
    """The Status pane: the last /affgrasp/status by then, expanded like the layout's raw message."""
    x0, y0, x1, _y1 = pane(img, "status", "Status (/affgrasp/status)")
    d = ImageDraw.Draw(img)
    f13, f15 = font(13), font(15)
    if status is None:
        d.text((x0 + 14, y0 + 14), "No /affgrasp/status logged yet.", font=f15, fill=TEXT)
        return
    m = status.msg
    rows = [("name", m.name, f13), ("level", level_name(m.level), f13), ("message", m.message, f15)]
    y = y0 + 10
    for key, value, f in rows:
        d.text((x0 + 14, y), key, font=f13, fill=MUTED)
        d.text((x0 + 100, y - (1 if f is f15 else 0)), value, font=f, fill=TEXT)
        y += 21
    d.text((x0 + 14, y), "values", font=f13, fill=MUTED)
    for kv in m.values:
        d.text((x0 + 100, y), kv.key, font=f13, fill=MUTED)
        d.text((x0 + 160, y), repr(kv.value) if not kv.value else kv.value, font=f13, fill=TEXT)
        y += 19
    d.text((x0 + 14, y + 4), f"logged {(status.log_ns - start) / 1e9:.2f} s into the bag; message {count} of the "
           "bag's by then", font=font(12), fill=MUTED)


def draw_task(img: Image.Image, task: Frame | None, start: int):
    x0, y0, _x1, _y1 = pane(img, "task", "Task (/affgrasp/task)")
    d = ImageDraw.Draw(img)
    if task is None:
        d.text((x0 + 14, y0 + 14), "No /affgrasp/task logged yet.", font=font(15), fill=TEXT)
        return
    d.text((x0 + 14, y0 + 14), "data", font=font(13), fill=MUTED)
    d.text((x0 + 100, y0 + 9), f'"{task.msg.data}"', font=font(22), fill=TEXT)
    d.text((x0 + 14, y0 + 50), f"logged {(task.log_ns - start) / 1e9:.2f} s into the bag (std_msgs/String .data)",
           font=font(12), fill=MUTED)


def tf_against_fk(topics: dict[str, list[Frame]], stamp: int, poses: dict[str, np.ndarray]) -> str | None:
    """A line on how far /tf + /tf_static (nearest `stamp`) put the URDF's links from the FK."""
    if not topics.get("/tf") and not topics.get("/tf_static"):
        return None
    tf = tf_poses(topics, stamp)
    common = [k for k in poses if k in tf and k != ROOT_FRAME]
    if not common:
        return "/tf reaches no URDF link from base_link"
    worst = max(float(np.linalg.norm(tf[k][:3, 3] - poses[k][:3, 3])) for k in common)
    return f"/tf + /tf_static at that stamp: {len(common)} links, within {worst * 1000:.1f} mm of the FK"


def render(bag: Path, at: float = 0.0) -> tuple[Image.Image, dict]:
    from sim_bridge.frames import colourise_depth

    start, topics = read_bag(bag)
    need = ["/camera/color/image_raw", "/camera/depth/image_raw", "/camera/color/camera_info", "/joint_states"]
    missing = [t for t in need if not topics.get(t)]
    if missing:
        raise SystemExit(f"{bag}: no {', '.join(missing)}")
    color = pick(topics["/camera/color/image_raw"], start + int(at * 1e9))
    depth = nearest_stamp(topics["/camera/depth/image_raw"], color.stamp_ns)
    info = nearest_stamp(topics["/camera/color/camera_info"], color.stamp_ns).msg
    js = nearest_stamp(topics["/joint_states"], color.stamp_ns)
    poses = link_poses(js.msg)
    t_rel = (color.log_ns - start) / 1e9
    sim_t = color.stamp_ns / 1e9
    t_label = f"(stamp {js.stamp_ns / 1e9:.3f} s)"

    img = Image.new("RGB", (W, H), BG)
    d = ImageDraw.Draw(img)
    d.text((10, 8), f"Aff-Grasp cell: {bag.name}  -  t = {t_rel:.2f} s into the bag (sim time {sim_t:.3f} s)  -  "
           "layout docs/foxglove/affgrasp_cell.json, drawn by tests/bags/render_view.py (not the Foxglove app)",
           font=font(15), fill=TITLE_FG)

    # colour, with the FK frames projected through CameraInfo (a check that the two agree)
    rgb = image_array(color.msg)
    x0, y0, s = paste_image(img, "color", f"Camera colour (/camera/color/image_raw, {color.msg.encoding} "
                            f"{color.msg.width}x{color.msg.height})", rgb)
    d.text((x0 + 8, PANES["color"][3] - 22), f"frame_id {color.msg.header.frame_id}; crosses: FK frames "
           "through CameraInfo", font=font(12), fill=(255, 255, 255), stroke_width=2, stroke_fill=(0, 0, 0))
    k = np.array(info.k).reshape(3, 3)
    cam_inv = np.linalg.inv(poses["camera_optical_frame"])
    for name, (dx, dy, anchor) in {"tcp": (10, -16, "la"), "base_link": (-10, 2, "ra")}.items():
        p = cam_inv @ np.append(poses[name][:3, 3], 1.0)
        if p[2] > 0:
            u, v = x0 + s * (k[0, 0] * p[0] / p[2] + k[0, 2]), y0 + s * (k[1, 1] * p[1] / p[2] + k[1, 2])
            d.line([(u - 9, v), (u + 9, v)], fill=(255, 230, 0), width=2)
            d.line([(u, v - 9), (u, v + 9)], fill=(255, 230, 0), width=2)
            d.text((u + dx, v + dy), f"{name} (FK)", font=font(13), fill=(255, 230, 0), anchor=anchor,
                   stroke_width=2, stroke_fill=(0, 0, 0))

    t_ns = start + int(at * 1e9)
    markers = markers_at(topics["/debug_overlay/markers"], t_ns) if "/debug_overlay/markers" in topics else None
    grasp = latest(topics.get("/primitive_executor/chosen_grasp"), t_ns)
    status = latest(topics.get("/affgrasp/status"), t_ns)
    task = latest(topics.get("/affgrasp/task"), t_ns)
    task_bag = markers is not None or "/affgrasp/status" in topics or "/affgrasp/task" in topics

    absent(img, "overlay", "Detections, masks, grasps (/debug_overlay/image)", [
        "/debug_overlay/image is not in this bag.",
        "tests/bags/make_task_bag.sh does not record it; the detections,",
        "parts and grasps are in /debug_overlay/markers, in the 3D pane.",
        "On the running cell this pane is debug_overlay's bgr8 image:",
        "the camera image with the detections, masks and grasps drawn over it.",
    ] if task_bag else [
        "/debug_overlay/image is not in the kept bags.",
        "They carry the camera, camera_info, /joint_states and /clock only.",
        "On the running cell this pane is debug_overlay's bgr8 image:",
        "the camera image with the detections, masks and grasps drawn over it.",
    ])

    dep = image_array(depth.msg)
    lo, hi = DEPTH_RANGE_M
    x0, y0, _ = paste_image(img, "depth", f"Depth (/camera/depth/image_raw, {lo}-{hi} m)",
                            colourise_depth(dep, lo, hi))
    # the colour bar of the depth ramp
    bar = colourise_depth(np.tile(np.linspace(lo, hi, 160, dtype=np.float32), (10, 1)), lo, hi)
    bx, by = PANES["depth"][2] - 190, PANES["depth"][3] - 34
    d.rectangle([bx - 8, by - 6, bx + 182, by + 28], fill=(255, 255, 255))
    img.paste(Image.fromarray(bar), (bx + 8, by))
    d.text((bx + 8, by + 12), f"{lo} m", font=font(12), fill=TEXT)
    d.text((bx + 168, by + 12), f"{hi} m", font=font(12), fill=TEXT, anchor="ra")
    valid = dep[np.isfinite(dep) & (dep > 0)]
    d.text((x0 + 8, y0 + 6), f"valid {valid.size} px, {valid.min():.2f}-{valid.max():.2f} m", font=font(13),
           fill=(255, 255, 255), stroke_width=2, stroke_fill=(0, 0, 0))

    tf_check = tf_against_fk(topics, js.stamp_ns, poses)
    if markers is None and grasp is None:
        pane(img, "scene", f"Cell in {ROOT_FRAME}: robot by FK of urdf/affgrasp_arm.urdf, camera frustum, frames")
    else:
        pane(img, "scene", f"Cell in {ROOT_FRAME}: robot by FK of urdf/affgrasp_arm.urdf, markers, chosen grasp, "
             "camera frustum, frames")
    nfaces = draw_scene(img, poses, info, t_label, markers, grasp and grasp.msg, tf_check)

    if "/affgrasp/status" in topics:
        draw_status(img, status, sum(f.log_ns <= t_ns for f in topics["/affgrasp/status"]), start)
    else:
        absent(img, "status", "Status (/affgrasp/status)", [
            "Not in the kept bags.",
            "Live: the cell's diagnostic_msgs/DiagnosticStatus,",
            "expanded: name, level, message and the",
            "stage / state / detail key-values.",
        ])
    if "/affgrasp/task" in topics:
        draw_task(img, task, start)
    else:
        absent(img, "task", "Task (/affgrasp/task)", [
            "Not in the kept bags.",
            "Live: the task text (std_msgs/String .data).",
        ])
    x0, y0, x1, y1 = pane(img, "joints", f"Joint states (/joint_states .position, stamp {js.stamp_ns / 1e9:.3f} s)")
    mono = ImageFont.load_default(size=14)
    prismatic = {"left_finger_joint", "right_finger_joint"}
    for i, (name, q) in enumerate(zip(js.msg.name, js.msg.position)):
        y = y0 + 12 + 22 * i
        unit = f"{q * 1000:7.1f} mm" if name in prismatic else f"{q:+7.4f} rad  ({math.degrees(q):+7.1f} deg)"
        d.text((x0 + 14, y), f"[{i}] {name}", font=mono, fill=TEXT)
        d.text((x0 + 220, y), unit, font=mono, fill=TEXT)
    return img, {"faces": nfaces, "t": t_rel, "joint_state_stamp_ns": js.stamp_ns, "color_stamp_ns": color.stamp_ns,
                 "markers": markers, "grasp": grasp and grasp.msg, "status": status and status.msg,
                 "task": task and task.msg.data, "tf_check": tf_check}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag", type=Path, help="a rosbag2 directory (metadata.yaml + MCAP) or one .mcap file")
    ap.add_argument("--out", type=Path, required=True, help="the PNG to write")
    ap.add_argument("--at", type=float, default=0.0, help="seconds from the bag's start (default 0: first frame)")
    args = ap.parse_args(argv)
    img, meta = render(args.bag, args.at)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    img.save(args.out, format="PNG", optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes; frame at {meta['t']:.2f} s, {meta['faces']} link faces)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
