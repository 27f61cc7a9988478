"""The MuJoCo scene of one simulated egocentric video: a textured table, a tool from the sim bridge's
object library, a target, clutter, a hand proxy (palm, fingers, forearm) and a head camera.

Tool and hand are mocap bodies: the script (``script.py``) sets their poses frame by frame; nothing
is simulated. Geom names follow the object library (``<instance>/<part>/<k>``), so segmentation
rendering gives the tool's part labels per pixel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

import affgrasp_objects as objlib

from . import AFFORDANCES

# Which target each functional affordance is used on, and the verb narrated for it. `contain` tools
# (pan, cup) get no tool-use clip: the pipeline falls back to the farthest point for them.
TARGETS = {"cut": ("cake", "loaf"), "stick": ("cake", "loaf"), "scoop": ("bowl",), "pound": ("board_with_nail",),
           "screw": ("board_with_nail",), "support": ("loaf", "cake")}
USE_VERB = {"cut": "cut", "stick": "stick", "scoop": "scoop", "pound": "hammer", "screw": "screw",
            "support": "lift"}
CLUTTER = ("block", "ball", "bottle", "box")
INSTANCE = {"tool": 1, "target": 2, "hand": 3, "arm": 4}  # instance ids in the ground-truth index

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


def yaw_quat(a: float) -> np.ndarray:
    return np.array([math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)])


def mat_quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).flatten())
    return q


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation (columns = camera x, y, z in world) of a MuJoCo camera at eye looking at target."""
    f = target - eye
    f = f / np.linalg.norm(f)
    x = np.cross(f, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    return np.stack([x, y, -f], axis=1)


def table_texture(rng: np.random.Generator, n: int = 256) -> np.ndarray:
    """A wood-grain or speckled RGB texture: enough corners for feature matching."""
    base = rng.uniform(0.25, 0.85, 3)
    alt = np.clip(base + rng.uniform(-0.3, 0.3, 3), 0, 1)
    yy, xx = np.mgrid[0:n, 0:n] / n
    cells = int(rng.integers(4, 12))
    g = rng.random((cells + 1, cells + 1))
    gx, gy = xx * cells, yy * cells
    i, j = gx.astype(int), gy.astype(int)
    fx, fy = gx - i, gy - j
    noise = (g[j, i] * (1 - fx) * (1 - fy) + g[j, i + 1] * fx * (1 - fy) + g[j + 1, i] * (1 - fx) * fy
             + g[j + 1, i + 1] * fx * fy)
    if rng.random() < 0.5:  # wood grain
        t = 0.5 + 0.5 * np.sin(2 * math.pi * (yy * rng.uniform(6, 20) + 2.0 * noise))
    else:  # speckle
        t = noise * 0.6 + 0.4 * (rng.random((n, n)) > 0.85)
    t = t[..., None]
    img = base * (1 - t) + alt * t
    img = img * (1 + rng.normal(0, 0.04, (n, n, 1)))
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


@dataclass
class SceneSpec:
    """Everything drawn for one video before its motion is scripted."""
    tool: str
    variant: int
    instance_seed: int
    tool_pos: np.ndarray
    tool_yaw: float
    target: str | None
    target_pos: np.ndarray | None
    clutter: list = field(default_factory=list)  # (type, variant, pos, yaw)
    skin: tuple = (0.8, 0.6, 0.5, 1.0)
    sleeve: tuple = (0.2, 0.2, 0.6, 1.0)
    looks: dict = field(default_factory=dict)  # part -> rgba or None (library colour)


class Scene:
    def __init__(self, spec: SceneSpec, rng: np.random.Generator, width: int, height: int, fovy: float):
        self.spec = spec
        self.obj = objlib.build_object(spec.tool, spec.variant, spec.instance_seed)
        parts = objlib.describe_parts(self.obj)["parts"]
        self.grasp_centroid = np.array(parts["grasp"]["centroid"])
        self.grasp_top = float(parts["grasp"]["aabb_max"][2])
        self.functional = self.obj.affordance
        self.functional_centroid = np.array(parts[self.functional]["centroid"])
        lo, hi = self.obj.aabb()
        self.tool_lo, self.tool_hi = lo, hi

        s = mujoco.MjSpec()
        s.modelname = "egoclip"
        s.visual.quality.offsamples = 4
        s.visual.global_.offwidth = width
        s.visual.global_.offheight = height
        s.visual.map.znear = 0.01
        s.visual.map.zfar = 10.0
        s.stat.extent = 1.0
        t = s.add_texture(name="table", type=mujoco.mjtTexture.mjTEXTURE_2D, width=256, height=256, nchannel=3)
        t.data = np.ascontiguousarray(table_texture(rng)).tobytes()
        m = s.add_material(name="table", texrepeat=[float(rng.uniform(1.5, 4))] * 2, texuniform=True)
        m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "table"
        wb = s.worldbody
        wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2.0, 2.0, 0.1], material="table")
        # a back wall with its own texture: the far part of the frame is not blank
        t2 = s.add_texture(name="wall", type=mujoco.mjtTexture.mjTEXTURE_2D, width=256, height=256, nchannel=3)
        t2.data = np.ascontiguousarray(table_texture(rng)).tobytes()
        m2 = s.add_material(name="wall", texrepeat=[2.0, 2.0], texuniform=True)
        m2.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "wall"
        wb.add_geom(name="wall", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.0, 0.01, 1.0], pos=[0.0, 1.0, 1.0],
                    material="wall")

        tb = wb.add_body(name="tool", mocap=True, pos=list(spec.tool_pos), quat=list(yaw_quat(spec.tool_yaw)))
        self._add_geoms(tb, "tool", self.obj, spec.looks)
        if spec.target is not None:
            self.target_obj = objlib.build_object(spec.target, int(rng.integers(0, 3)), int(rng.integers(1, 1 << 30)))
            b = wb.add_body(name="target", pos=list(spec.target_pos), quat=list(yaw_quat(float(rng.uniform(-3, 3)))))
            self._add_geoms(b, "target", self.target_obj, {})
            self.target_top = float(spec.target_pos[2] + self.target_obj.aabb()[1][2])
            self.target_radius = float(self.target_obj.footprint_radius())
        for c, (ctype, cvar, cpos, cyaw) in enumerate(spec.clutter):
            cobj = objlib.build_object(ctype, cvar, 0)
            b = wb.add_body(name=f"clutter{c}", pos=list(cpos), quat=list(yaw_quat(cyaw)))
            self._add_geoms(b, f"clutter{c}", cobj, {})
        self._add_hand(wb, spec)
        wb.add_light(name="sun", pos=[0.0, 0.0, 3.0], dir=list(-np.array([rng.uniform(-0.4, 0.4),
                                                                          rng.uniform(-0.4, 0.4), 1.0])),
                     diffuse=[float(rng.uniform(0.4, 0.7))] * 3, specular=[0.1] * 3, castshadow=False,
                     type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        wb.add_camera(name="head", pos=[0.0, 0.0, 0.5], quat=[1.0, 0.0, 0.0, 0.0], fovy=fovy)
        self.model = s.compile()
        self.model.vis.headlight.ambient[:] = float(rng.uniform(0.25, 0.45))
        self.model.vis.headlight.diffuse[:] = float(rng.uniform(0.3, 0.5))
        self.data = mujoco.MjData(self.model)
        mdl = self.model
        self.cam = mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_CAMERA, "head")
        self.tool_mocap = mdl.body_mocapid[mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_BODY, "tool")]
        self.hand_mocap = mdl.body_mocapid[mujoco.mj_name2id(mdl, mujoco.mjtObj.mjOBJ_BODY, "hand")]
        # geom id -> part class (tool only) and -> instance id (tool 1, target 2, hand 3, arm 4, clutter 5+)
        self.geom_class = np.zeros(mdl.ngeom + 1, np.uint8)
        self.geom_instance = np.zeros(mdl.ngeom + 1, np.uint8)
        for g in range(mdl.ngeom):
            parsed = objlib.parse_geom_name(mujoco.mj_id2name(mdl, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
            if parsed is None:
                continue
            inst, part, _ = parsed
            if inst == "tool":
                self.geom_class[g] = AFFORDANCES.index(part) + 1
            if inst in INSTANCE:
                self.geom_instance[g] = INSTANCE[inst]
            elif inst.startswith("clutter"):
                self.geom_instance[g] = 5 + int(inst[len("clutter"):])

    @staticmethod
    def _add_geoms(body, inst: str, obj, looks: dict) -> None:
        counters: dict[str, int] = {}
        for g in obj.geoms:
            k = counters.get(g.part, 0)
            counters[g.part] = k + 1
            size = (list(g.size) + [0.0, 0.0, 0.0])[:3]
            rgba = looks.get(g.part) or g.rgba
            body.add_geom(name=objlib.geom_name(inst, g.part, k), type=_GEOM_TYPES[g.type], size=size,
                          pos=list(g.pos), quat=list(g.quat), rgba=list(rgba))

    @staticmethod
    def _add_hand(wb, spec: SceneSpec) -> None:
        """Hand frame: x = finger direction, z = back of the hand; the forearm leaves towards -x, rising."""
        h = wb.add_body(name="hand", mocap=True, pos=[0.0, -2.0, -1.0])
        cap = mujoco.mjtGeom.mjGEOM_CAPSULE
        h.add_geom(name="hand/skin/0", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[0.045, 0.042, 0.014],
                   rgba=list(spec.skin))
        k = 1
        curl = math.radians(35)
        qc = np.array([math.cos((math.pi / 2 + curl) / 2), 0.0, math.sin((math.pi / 2 + curl) / 2), 0.0])
        for y, L in ((-0.027, 0.022), (-0.009, 0.026), (0.009, 0.025), (0.027, 0.019)):
            cx = 0.04 + L * math.cos(curl)
            h.add_geom(name=f"hand/skin/{k}", type=cap, size=[0.0085, L], pos=[cx, y, -0.004 - L * math.sin(curl)],
                       quat=list(qc), rgba=list(spec.skin))
            k += 1
        # the thumb, on the left of the right hand's palm (+y), pointing forward and down
        qt = np.array([math.cos(0.9), 0.35 * math.sin(0.9), math.sin(0.9), 0.0])
        qt /= np.linalg.norm(qt)
        h.add_geom(name=f"hand/skin/{k}", type=cap, size=[0.01, 0.022], pos=[0.02, 0.048, -0.01], quat=list(qt),
                   rgba=list(spec.skin))
        rise = math.radians(25)
        qa = np.array([math.cos((math.pi / 2 + rise) / 2), 0.0, -math.sin((math.pi / 2 + rise) / 2), 0.0])
        L = 0.12
        h.add_geom(name="arm/skin/0", type=cap, size=[0.024, L],
                   pos=[-0.045 - L * math.cos(rise), 0.0, L * math.sin(rise)], quat=list(qa), rgba=list(spec.sleeve))

    def set_pose(self, hand_pos, hand_quat, tool_pos, tool_quat, cam_pos, cam_R) -> None:
        d = self.data
        d.mocap_pos[self.hand_mocap] = hand_pos
        d.mocap_quat[self.hand_mocap] = hand_quat
        d.mocap_pos[self.tool_mocap] = tool_pos
        d.mocap_quat[self.tool_mocap] = tool_quat
        self.model.cam_pos[self.cam] = cam_pos
        self.model.cam_quat[self.cam] = mat_quat(cam_R)
        mujoco.mj_forward(self.model, d)


class Renderer:
    """RGB and (part label, instance) images of a scene; close it (or use ``with``)."""

    def __init__(self, scene: Scene, width: int, height: int):
        self.scene = scene
        self._r = mujoco.Renderer(scene.model, height=height, width=width)

    def close(self) -> None:
        self._r.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def render(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, sc = self._r, self.scene
        r.update_scene(sc.data, camera=sc.cam)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        rgb = r.render().copy()
        r.enable_segmentation_rendering()
        try:
            seg = r.render().copy()
        finally:
            r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        idx = np.where(geom >= 0, geom, sc.model.ngeom)
        return rgb, sc.geom_class[idx], sc.geom_instance[idx]
