"""Renders object crops: RGB, metric depth and per-pixel affordance labels.

One *scene* = one tool instance from the sim bridge's object library lying on a textured table,
with clutter (targets and distractors from the same library) around it and an optional floating
occluder. A scene is compiled once and rendered from several *views* (camera pose, lighting,
materials and occluder change per view). A view is a square crop around the tool as the cell camera
would see it: the render covers the tool's projected box plus a margin, is resampled to the number
of pixels the cell camera (640x480, fovy 58) would have for that crop, then resized to 224x224.

Labels: 0 = background (table, clutter, occluder, sky); k = AFFORDANCES[k - 1] for pixels of the
tool's geoms, from the part label in the geom name ``<instance>/<part>/<k>``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from PIL import Image

import affgrasp_objects as objlib

from .. import AFFORDANCES, TOOLS
from .domains import CELL_FOCAL_PX, Domain
from .textures import make_texture, sample_colour, sample_metal

CLUTTER_TYPES = ("block", "ball", "bottle", "box", "cake", "bowl", "board_with_nail", "loaf")
OUT_SIZE = 224
TARGET_ID = "tool"
N_BANK = 8  # textured materials per scene for objects
N_TABLE = 3  # textured materials per scene for the table
MIN_VISIBLE = 0.03  # a view is kept when the tool covers at least this fraction of the crop

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


@dataclass
class Sample:
    rgb: np.ndarray  # 224x224x3 uint8
    depth_mm: np.ndarray  # 224x224 uint16, 0 = no return
    label: np.ndarray  # 224x224 uint8, 0 = background, k = AFFORDANCES[k - 1]
    meta: dict


def _yaw_quat(a: float) -> list[float]:
    return [math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)]


def _yaw_mat(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_quat(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(quat wxyz, 3x3 rotation) of a MuJoCo camera at ``eye`` looking at ``target``
    (camera frame: -z forward, +y up, +x right)."""
    f = target - eye
    f = f / np.linalg.norm(f)
    up = np.array([0.0, 0.0, 1.0])
    if abs(float(np.dot(f, up))) > 0.999:
        up = np.array([0.0, 1.0, 0.0])
    x = np.cross(f, up)
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    R = np.stack([x, y, -f], axis=1)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.flatten())
    return q, R


def _add_texture(spec, name: str, rgb: np.ndarray) -> None:
    t = spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=rgb.shape[1],
                         height=rgb.shape[0], nchannel=3)
    t.data = np.ascontiguousarray(rgb).tobytes()


class Scene:
    """A compiled scene and what its views need to know about it."""

    def __init__(self, domain: Domain, rng: np.random.Generator, tool: str):
        self.domain = domain
        self.tool = tool
        self.variant = int(rng.choice(domain.variants))
        lo, hi = domain.instance_seed_range
        self.instance_seed = int(rng.integers(lo, hi))
        self.obj = objlib.build_object(tool, self.variant, self.instance_seed)
        self.yaw = float(rng.uniform(-math.pi, math.pi))
        spec = mujoco.MjSpec()
        spec.modelname = "gat_crop"
        spec.visual.quality.offsamples = 0  # as the cell: no MSAA (it smears depth at edges)
        spec.visual.global_.offwidth = domain.render_size
        spec.visual.global_.offheight = domain.render_size
        spec.visual.map.znear = 0.01
        spec.visual.map.zfar = 20.0
        spec.stat.extent = 1.0

        # texture banks: objects and table
        kinds_o, kinds_t = domain.object_textures, domain.table_textures
        for i in range(N_BANK):
            kind = str(rng.choice(kinds_o))
            c1, c2 = sample_colour(rng, domain.palette), sample_colour(rng, domain.palette)
            _add_texture(spec, f"otex{i}", make_texture(kind, rng, c1, c2))
            m = spec.add_material(name=f"omat{i}", texrepeat=[float(rng.uniform(1, 4))] * 2, texuniform=True)
            m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"otex{i}"
        for i in range(N_TABLE):
            kind = str(rng.choice(kinds_t))
            c1, c2 = sample_colour(rng, domain.palette), sample_colour(rng, domain.palette)
            _add_texture(spec, f"ttex{i}", make_texture(kind, rng, c1, c2, n=128))
            m = spec.add_material(name=f"tmat{i}", texrepeat=[float(rng.uniform(2, 12))] * 2, texuniform=True)
            m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"ttex{i}"
        spec.add_material(name="metal", specular=0.8, shininess=0.8)
        spec.add_material(name="plain", specular=0.2, shininess=0.3)

        wb = spec.worldbody
        wb.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3.0, 3.0, 0.1], material="tmat0")
        # the tool
        body = wb.add_body(name=TARGET_ID, pos=[0.0, 0.0, self.obj.rest_height], quat=_yaw_quat(self.yaw))
        self._add_geoms(body, TARGET_ID, self.obj)
        # clutter around it
        self.clutter: list[dict] = []
        r_tool = self.obj.footprint_radius()
        for c in range(int(rng.integers(domain.n_clutter[0], domain.n_clutter[1] + 1))):
            ctype = str(rng.choice(CLUTTER_TYPES))
            cobj = objlib.build_object(ctype, int(rng.integers(0, 3)), int(rng.integers(1, 1 << 30)))
            ang = rng.uniform(-math.pi, math.pi)
            dist = (r_tool + cobj.footprint_radius()) * rng.uniform(0.75, 1.4)
            pos = [dist * math.cos(ang), dist * math.sin(ang), cobj.rest_height]
            cid = f"clutter{c}"
            b = wb.add_body(name=cid, pos=pos, quat=_yaw_quat(float(rng.uniform(-math.pi, math.pi))))
            self._add_geoms(b, cid, cobj)
            self.clutter.append({"type": ctype, "variant": cobj.variant})
        # occluder: a floating box, parked far away when a view has none
        ob = wb.add_body(name="occluder", pos=[0.0, 0.0, -50.0])
        ob.add_geom(name="occluder/geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.02],
                    rgba=[0.5, 0.5, 0.5, 1.0])
        for k in range(2):
            wb.add_light(name=f"light{k}", pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], diffuse=[0.5] * 3,
                         specular=[0.1] * 3, castshadow=True, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        wb.add_camera(name="crop", pos=[0.0, -0.5, 0.5], quat=[1.0, 0.0, 0.0, 0.0], fovy=30.0)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "crop")
        self.occ_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "occluder")
        self.occ_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "occluder/geom")
        self.table_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
        self.mat = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, i): i for i in range(m.nmat)}
        # geom id -> class (0 background), and the tool's / clutter's geoms grouped by part
        self.geom_class = np.zeros(m.ngeom + 1, dtype=np.uint8)
        self.tool_parts: dict[str, list[int]] = {}
        self.clutter_geoms: list[list[int]] = [[] for _ in self.clutter]
        self.default_rgba = m.geom_rgba.copy()
        for g in range(m.ngeom):
            parsed = objlib.parse_geom_name(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
            if parsed is None:
                continue
            inst, part, _ = parsed
            if inst == TARGET_ID:
                self.geom_class[g] = AFFORDANCES.index(part) + 1
                self.tool_parts.setdefault(part, []).append(g)
            elif inst.startswith("clutter"):
                self.clutter_geoms[int(inst[len("clutter"):])].append(g)
        # world-frame corners of the tool's bounding box, and its centre
        lo, hi = self.obj.aabb()
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        self.corners = corners @ _yaw_mat(self.yaw).T + np.array([0.0, 0.0, self.obj.rest_height])
        self.centre = self.corners.mean(axis=0)
        self.half_size = float(np.linalg.norm(hi - lo) / 2)

    @staticmethod
    def _add_geoms(body, inst: str, obj: objlib.ObjectSpec) -> None:
        counters: dict[str, int] = {}
        for g in obj.geoms:
            k = counters.get(g.part, 0)
            counters[g.part] = k + 1
            size = (list(g.size) + [0.0, 0.0, 0.0])[:3]
            body.add_geom(name=objlib.geom_name(inst, g.part, k), type=_GEOM_TYPES[g.type], size=size,
                          pos=list(g.pos), quat=list(g.quat), rgba=list(g.rgba))


class SceneRenderer:
    """Renders the views of one scene; owns a MuJoCo Renderer (close it, or use ``with``)."""

    def __init__(self, scene: Scene):
        self.scene = scene
        n = scene.domain.render_size
        self._r = mujoco.Renderer(scene.model, height=n, width=n)

    def close(self) -> None:
        self._r.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # --- per-view randomisation -----------------------------------------------------------------
    def _materials(self, rng: np.random.Generator) -> dict:
        sc, d, m = self.scene, self.scene.domain, self.scene.model
        m.geom_rgba[:] = sc.default_rgba
        m.geom_matid[:] = -1
        for i in range(N_BANK):  # tint of each textured material
            mid = sc.mat[f"omat{i}"]
            m.mat_rgba[mid, :3] = rng.uniform(0.75, 1.0, 3) if rng.random() < 0.7 else sample_colour(rng, d.palette)
            m.mat_specular[mid] = rng.uniform(0.0, 0.6)
            m.mat_shininess[mid] = rng.uniform(0.1, 0.9)
        looks = {}
        for part, geoms in sc.tool_parts.items():
            functional = part != "grasp"
            k = rng.random()
            if k < d.p_library_colours:
                look = "library"
                rgba = None
                mid = sc.mat["plain"]
            elif functional and k < d.p_library_colours + (1 - d.p_library_colours) * d.p_metal_functional:
                look = "metal"
                rgba = np.append(sample_metal(rng, d.palette), 1.0)
                mid = sc.mat["metal"]
            elif rng.random() < 0.5:
                look = "colour"
                rgba = np.append(sample_colour(rng, d.palette), 1.0)
                mid = sc.mat["plain"]
            else:
                look = "texture"
                rgba = None
                mid = sc.mat[f"omat{int(rng.integers(N_BANK))}"]
            for g in geoms:
                m.geom_matid[g] = mid
                if rgba is not None:
                    m.geom_rgba[g] = rgba
            looks[part] = look
        m.mat_specular[sc.mat["metal"]] = rng.uniform(0.5, 1.0)
        m.mat_shininess[sc.mat["metal"]] = rng.uniform(0.5, 1.0)
        for geoms in sc.clutter_geoms:
            if rng.random() < 0.5:
                mid = sc.mat[f"omat{int(rng.integers(N_BANK))}"]
                for g in geoms:
                    m.geom_matid[g] = mid
        m.geom_matid[sc.table_geom] = sc.mat[f"tmat{int(rng.integers(N_TABLE))}"]
        m.geom_rgba[sc.table_geom] = [1.0, 1.0, 1.0, 1.0]
        return looks

    def _lights(self, rng: np.random.Generator) -> bool:
        d, m = self.scene.domain, self.scene.model
        shadows = bool(rng.random() < d.p_shadows)
        if d.light_scheme == "warm_cool":
            self._warm_key_cool_fill(rng, shadows)
        else:
            self._random_lights(rng, shadows)
        h = rng.uniform(*d.headlight)
        m.vis.headlight.ambient[:] = h * 0.6
        m.vis.headlight.diffuse[:] = h
        m.vis.headlight.specular[:] = 0.05
        return shadows

    def _warm_key_cool_fill(self, rng: np.random.Generator, shadows: bool) -> None:
        """AED-sim-2's lighting: a warm key light low over the table (tungsten, 15-35 degrees up)
        and cool fill lights from the other side (daylight through a window)."""
        d, m = self.scene.domain, self.scene.model
        key_az = rng.uniform(-math.pi, math.pi)
        for k in range(m.nlight):
            az = key_az if k == 0 else key_az + math.pi + rng.uniform(-0.8, 0.8)
            el = math.radians(rng.uniform(15, 35) if k == 0 else rng.uniform(40, 80))
            m.light_dir[k] = -np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
            inten = rng.uniform(*d.light_intensity) * (1.0 if k == 0 else rng.uniform(0.2, 0.5))
            tint = np.array([1.0, 0.78, 0.5]) if k == 0 else np.array([0.65, 0.8, 1.0])
            m.light_diffuse[k] = np.clip(inten * tint * (1.0 + rng.uniform(-d.light_tint, d.light_tint, 3)), 0, 1.5)
            m.light_specular[k] = rng.uniform(0.1, 0.4)
            m.light_castshadow[k] = shadows and k == 0

    def _random_lights(self, rng: np.random.Generator, shadows: bool) -> None:
        d, m = self.scene.domain, self.scene.model
        for k in range(m.nlight):
            az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(35), math.radians(88))
            m.light_dir[k] = -np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
            inten = rng.uniform(*d.light_intensity) * (1.0 if k == 0 else rng.uniform(0.0, 0.6))
            tint = 1.0 + rng.uniform(-d.light_tint, d.light_tint, 3)
            m.light_diffuse[k] = np.clip(inten * tint, 0, 1.5)
            m.light_specular[k] = rng.uniform(0.0, 0.3)
            m.light_castshadow[k] = shadows and k == 0

    def _camera(self, rng: np.random.Generator) -> dict:
        sc, d, m = self.scene, self.scene.domain, self.scene.model
        dist = rng.uniform(*d.distance)
        el = math.radians(rng.uniform(*d.elevation_deg))
        az = rng.uniform(-math.pi, math.pi)
        look = sc.centre + rng.uniform(-1, 1, 3) * d.centre_jitter * sc.half_size * np.array([1.0, 1.0, 0.3])
        eye = look + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
        q, R = look_at_quat(eye, look)
        # projected half extent of the tool's box (camera looks along -z)
        pc = (sc.corners - eye) @ R
        depth = -pc[:, 2]
        half = float(max(np.max(np.abs(pc[:, 0] / depth)), np.max(np.abs(pc[:, 1] / depth))))
        half *= 1.0 + rng.uniform(*d.margin)
        fovy = math.degrees(2 * math.atan(half))
        m.cam_pos[sc.cam_id] = eye
        m.cam_quat[sc.cam_id] = q
        m.cam_fovy[sc.cam_id] = fovy
        native = int(round(2 * half * CELL_FOCAL_PX))
        return {"eye": eye, "R": R, "distance": dist, "elevation_deg": math.degrees(el), "fovy_deg": fovy,
                "native_px": native}

    def _occluder(self, rng: np.random.Generator, cam: dict) -> bool:
        sc, d, m = self.scene, self.scene.domain, self.scene.model
        if rng.random() >= d.p_occluder:
            m.body_pos[sc.occ_body] = [0.0, 0.0, -50.0]
            return False
        p = sc.corners[int(rng.integers(8))] * 0.6 + sc.centre * 0.4
        f = rng.uniform(0.25, 0.7)
        pos = p + f * (cam["eye"] - p)
        s = sc.half_size * (1 - f) * rng.uniform(0.12, 0.35)
        m.body_pos[sc.occ_body] = pos
        q = rng.normal(size=4)
        m.body_quat[sc.occ_body] = q / np.linalg.norm(q)
        m.geom_size[sc.occ_geom] = [s * rng.uniform(0.5, 1.5), s * rng.uniform(0.5, 1.5), s * rng.uniform(0.5, 1.5)]
        m.geom_rgba[sc.occ_geom] = np.append(sample_colour(rng, d.palette), 1.0)
        if rng.random() < 0.5:
            m.geom_matid[sc.occ_geom] = sc.mat[f"omat{int(rng.integers(N_BANK))}"]
        return True

    # --- rendering ----------------------------------------------------------------------------
    def _render(self, shadows: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, sc = self._r, self.scene
        mujoco.mj_forward(sc.model, sc.data)
        r.update_scene(sc.data, camera=sc.cam_id)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        rgb = r.render().copy()
        r.enable_depth_rendering()
        try:
            depth = r.render().astype(np.float32, copy=True)
        finally:
            r.disable_depth_rendering()
        zfar = float(sc.model.vis.map.zfar * sc.model.stat.extent)
        depth[depth >= 0.999 * zfar] = 0.0
        r.enable_segmentation_rendering()
        try:
            seg = r.render().copy()
        finally:
            r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        label = self.scene.geom_class[np.where(geom >= 0, geom, self.scene.model.ngeom)]
        return rgb, depth, label

    def view(self, rng: np.random.Generator, tries: int = 6) -> Sample | None:
        """One crop, or None when the tool stays (nearly) hidden after ``tries`` camera draws."""
        for _ in range(tries):
            looks = self._materials(rng)
            shadows = self._lights(rng)
            cam = self._camera(rng)
            occluded = self._occluder(rng, cam)
            rgb, depth, label = self._render(shadows)
            if np.mean(label > 0) < MIN_VISIBLE:
                continue
            native = max(self.scene.domain.min_native_px, cam["native_px"])
            return Sample(*_to_output(rgb, depth, label, native), meta={
                "tool": self.scene.tool, "variant": self.scene.variant,
                "instance_seed": self.scene.instance_seed,
                "affordance": objlib.TOOL_AFFORDANCE[self.scene.tool],
                "camera_distance_m": round(cam["distance"], 4),
                "elevation_deg": round(cam["elevation_deg"], 2), "fovy_deg": round(cam["fovy_deg"], 3),
                "native_px": int(native), "looks": looks, "shadows": shadows, "occluder": occluded,
                "clutter": [c["type"] for c in self.scene.clutter],
            })
        return None


def _to_output(rgb: np.ndarray, depth: np.ndarray, label: np.ndarray, native: int):
    """Resample a render to the crop's native resolution, then to OUT_SIZE (labels: nearest, from
    the full-resolution render)."""
    img = Image.fromarray(rgb)
    dimg = Image.fromarray(depth, mode="F")
    if native < img.width:
        img = img.resize((native, native), Image.Resampling.BOX)
        dimg = dimg.resize((native, native), Image.Resampling.NEAREST)
    img = img.resize((OUT_SIZE, OUT_SIZE), Image.Resampling.BILINEAR)
    dimg = dimg.resize((OUT_SIZE, OUT_SIZE), Image.Resampling.NEAREST)
    lab = Image.fromarray(label).resize((OUT_SIZE, OUT_SIZE), Image.Resampling.NEAREST)
    d = np.asarray(dimg, dtype=np.float32)
    depth_mm = np.clip(np.round(d * 1000.0), 0, 65535).astype(np.uint16)
    return np.asarray(img, dtype=np.uint8), depth_mm, np.asarray(lab, dtype=np.uint8)


def render_scene(domain: Domain, seed: int, scene_index: int) -> list[Sample]:
    """All views of one scene, deterministic in (domain, seed, scene_index)."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(scene_index), sum(map(ord, domain.name))])
    tool = TOOLS[scene_index % len(TOOLS)]
    scene = Scene(domain, rng, tool)
    out = []
    with SceneRenderer(scene) as r:
        for _ in range(domain.views_per_scene):
            s = r.view(rng)
            if s is not None:
                out.append(s)
    return out
