"""Scene YAML: which objects lie where on the table.

    objects:
      - {id: knife_1, type: knife, variant: 0, xyz: [0.45, 0.10, 0.0], yaw: 0.3}
      - {id: cup_1, type: cup, xyz: [0.40, 0.15, 0.0], contents: {type: bean, count: 24}}
    target: cake_1        # optional: the id of the task's target object
    seed: 0               # optional: jitters object sizes/colours (0 = nominal); the node's `seed`
                          # parameter, when not 0, overrides it
    description: "..."    # optional free text
    disturb: {object: knife_1, by: [0.02, -0.08, 0.0]}  # optional: a test of grasp recovery
    slip: {object: hammer_1, after_held_s: 4.0, by: [0.0, 0.05, 0.0]}  # optional: a test of regrasp

xyz places the object in base_link: x, y of its body origin (the centre of its bounding box) and
z = the height of its lowest point above the table top: 0 rests it on the table, z > 0 drops it from
that height (the builder lifts the body origin by the object's rest height). yaw in rad about z.
`contents` fills a container (cup, pan, ladle, bowl) with `count` loose items (affgrasp_objects
item types; optional `variant`): free bodies `<id>_<type>_<k>` dropped in layers into its cavity.
`disturb` moves one object by `by` (m, base_link; |by| <= 0.3, z >= 0) the moment the first arm
trajectory arrives: after the cell perceived the scene and before its grasp closes, so the first
grasp finds nothing where the object was seen.
`slip` takes one object out of the gripper once it has been held for `after_held_s` s of sim time
(by the sim's ground truth, 0 < after_held_s <= 60; contact lost for less than 0.5 s, as at a
strike's impact, does not restart the count): it lands at rest where it lay at the start,
moved by `by` (as `disturb`'s), and the fingers close on nothing, as they do when a tool slips out
in use. It happens once.
Every problem raises :class:`SceneError` naming the file, the object and the problem; nothing is
half-loaded.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

import affgrasp_objects as objlib

# The table top, in base_link (top surface at z = 0).
TABLE_X = (-0.2, 0.9)
TABLE_Y = (-0.6, 0.6)
# The robot's base cylinder (radius 0.07 m at the origin) plus clearance: no object there.
BASE_KEEPOUT_R = 0.09

SCENE_KEYS = {"objects", "target", "seed", "description", "disturb", "slip"}
DISTURB_KEYS = {"object", "by"}
SLIP_KEYS = {"object", "after_held_s", "by"}
MAX_DISTURB = 0.3
MAX_SLIP_AFTER = 60.0
OBJECT_KEYS = {"id", "type", "variant", "xyz", "yaw", "contents"}
CONTENTS_KEYS = {"type", "count", "variant"}
MAX_CONTENTS = 120
ITEM_SPACING = 0.013  # m between item centres in a layer
ITEM_LAYER = 0.009  # m between layers
OBJECT_REQUIRED = {"id", "type", "xyz"}
_ID_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class SceneError(ValueError):
    pass


@dataclass(frozen=True)
class PlacedObject:
    id: str
    type: str
    variant: int
    xyz: tuple[float, float, float]
    yaw: float
    spec: objlib.ObjectSpec

    @property
    def height(self) -> float:
        lo, hi = self.spec.aabb()
        return float(hi[2] - lo[2])

    def body_position(self) -> tuple[float, float, float]:
        """Where the body origin starts: lifted so the lowest point is xyz[2] above the table."""
        return (self.xyz[0], self.xyz[1], self.xyz[2] + self.spec.rest_height)

    def corners_xy(self) -> np.ndarray:
        """The footprint rectangle's 4 corners in the table frame."""
        lo, hi = self.spec.aabb()
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        pts = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        R = np.array([[c, -s], [s, c]])
        return pts @ R.T + np.array(self.xyz[:2])


@dataclass(frozen=True)
class Scene:
    path: str
    objects: tuple[PlacedObject, ...]
    target: str | None = None
    seed: int = 0
    description: str = ""
    by_id: dict = field(default_factory=dict, compare=False)
    # (object id, its move in base_link, m) at the first arm trajectory
    disturb: tuple[str, tuple[float, float, float]] | None = None
    # (object id, s held before it slips out, its move from where it lay at the start, m)
    slip: tuple[str, float, tuple[float, float, float]] | None = None

    def get(self, obj_id: str) -> PlacedObject:
        return self.by_id[obj_id]


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _rects_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test for two convex quads (4x2 corners each)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() <= pb.min() + 1e-9 or pb.max() <= pa.min() + 1e-9:
                return False
    return True


def parse_scene(data, source: str = "<scene>", seed_override: int | None = None) -> Scene:
    """Validate a parsed YAML document. ``seed_override`` (when not None and not 0) replaces the
    scene's own seed."""
    def err(msg):
        raise SceneError(f"scene {source}: {msg}")

    if not isinstance(data, dict):
        err("the top level must be a mapping with an `objects` list")
    unknown = set(data) - SCENE_KEYS
    if unknown:
        err(f"unknown key(s) {sorted(unknown)} (allowed: {sorted(SCENE_KEYS)})")
    objs = data.get("objects")
    if not isinstance(objs, list) or not objs:
        err("`objects` must be a non-empty list")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool):
        err(f"`seed` must be an integer, got {seed!r}")
    if seed_override:
        seed = int(seed_override)
    placed: list[PlacedObject] = []
    by_id: dict[str, PlacedObject] = {}
    for i, o in enumerate(objs):
        where = f"object #{i}"
        if not isinstance(o, dict):
            err(f"{where}: must be a mapping, got {o!r}")
        oid = o.get("id")
        if isinstance(oid, str):
            where = f"object {oid!r}"
        unknown = set(o) - OBJECT_KEYS
        if unknown:
            err(f"{where}: unknown key(s) {sorted(unknown)} (allowed: {sorted(OBJECT_KEYS)})")
        missing = OBJECT_REQUIRED - set(o)
        if missing:
            err(f"{where}: missing key(s) {sorted(missing)}")
        if not isinstance(oid, str) or not _ID_RE.match(oid):
            err(f"{where}: id must be a name of letters, digits and '_' starting with a letter, got {oid!r}")
        if oid in by_id:
            err(f"{where}: duplicate id {oid!r}")
        otype = o["type"]
        if not isinstance(otype, str) or otype not in objlib.types() + objlib.held_out_types():
            err(f"{where}: unknown object type {otype!r} (known: {', '.join(objlib.types())}; "
                f"held out, for generalization trials: {', '.join(objlib.held_out_types())})")
        variant = o.get("variant", 0)
        xyz = o["xyz"]
        if not (isinstance(xyz, list) and len(xyz) == 3 and all(_num(v) for v in xyz)):
            err(f"{where}: xyz must be a list of 3 numbers, got {xyz!r}")
        if xyz[2] < 0:
            err(f"{where}: xyz z = {xyz[2]} is below the table top (z >= 0; 0 rests on the table)")
        yaw = o.get("yaw", 0.0)
        if not _num(yaw):
            err(f"{where}: yaw must be a number (rad), got {yaw!r}")
        try:
            spec = objlib.build_object(otype, variant, seed)
        except ValueError as e:
            err(f"{where}: {e}")
        p = PlacedObject(oid, otype, variant, (float(xyz[0]), float(xyz[1]), float(xyz[2])), float(yaw), spec)
        corners = p.corners_xy()
        if (corners[:, 0].min() < TABLE_X[0] or corners[:, 0].max() > TABLE_X[1]
                or corners[:, 1].min() < TABLE_Y[0] or corners[:, 1].max() > TABLE_Y[1]):
            err(f"{where}: off the table (footprint x {corners[:, 0].min():.3f}..{corners[:, 0].max():.3f}, "
                f"y {corners[:, 1].min():.3f}..{corners[:, 1].max():.3f}; table x {TABLE_X[0]}..{TABLE_X[1]}, "
                f"y {TABLE_Y[0]}..{TABLE_Y[1]})")
        # the robot base: the footprint rectangle must keep clear of the base cylinder
        dmin = _point_rect_distance(np.zeros(2), corners)
        if dmin < BASE_KEEPOUT_R:
            err(f"{where}: overlaps the robot base (footprint {dmin:.3f} m from the base axis, "
                f"needs >= {BASE_KEEPOUT_R} m)")
        for q in placed:
            if _rects_overlap(corners, q.corners_xy()):
                lo_p, hi_p = p.xyz[2], p.xyz[2] + p.height
                lo_q, hi_q = q.xyz[2], q.xyz[2] + q.height
                if lo_p < hi_q and lo_q < hi_p:
                    err(f"{where}: footprint overlaps object {q.id!r}")
        placed.append(p)
        by_id[oid] = p
        if "contents" in o:
            for item in _fill(p, o["contents"], seed, err, where):
                if item.id in by_id:
                    err(f"{where}: its contents' id {item.id!r} is taken")
                placed.append(item)
                by_id[item.id] = item
    target = data.get("target")
    if target is not None and target not in by_id:
        err(f"target {target!r} is not the id of an object in the scene")
    desc = data.get("description", "")
    if not isinstance(desc, str):
        err("`description` must be a string")
    disturb = _disturb(data.get("disturb"), by_id, err) if "disturb" in data else None
    slip = _slip(data.get("slip"), by_id, err) if "slip" in data else None
    return Scene(source, tuple(placed), target, int(seed), desc, by_id, disturb, slip)


def _moved_object(key: str, d, keys: set, by_id: dict, err) -> tuple[str, tuple[float, float, float]]:
    """The object and its move `by` of a `disturb` or `slip` mapping with exactly `keys`."""
    if not isinstance(d, dict) or set(d) != keys:
        err(f"`{key}` must be a mapping with exactly {sorted(keys)}, got {d!r}")
    oid, by = d["object"], d["by"]
    if oid not in by_id or by_id[oid].spec.category == objlib.ITEM_LABEL:
        err(f"{key}: {oid!r} is not the id of an object in the scene")
    if objlib.type_info(by_id[oid].type).kinematic:
        err(f"{key}: {oid!r} is a {by_id[oid].type}, which moves by itself")
    if not (isinstance(by, list) and len(by) == 3 and all(_num(v) for v in by)):
        err(f"{key}: by must be a list of 3 numbers (m), got {by!r}")
    if math.hypot(*by) > MAX_DISTURB or by[2] < 0:
        err(f"{key}: by {by} must be at most {MAX_DISTURB} m long, with z >= 0")
    return oid, (float(by[0]), float(by[1]), float(by[2]))


def _disturb(d, by_id: dict, err) -> tuple[str, tuple[float, float, float]]:
    return _moved_object("disturb", d, DISTURB_KEYS, by_id, err)


def _slip(d, by_id: dict, err) -> tuple[str, float, tuple[float, float, float]]:
    oid, by = _moved_object("slip", d, SLIP_KEYS, by_id, err)
    after = d["after_held_s"]
    if not (_num(after) and 0 < after <= MAX_SLIP_AFTER):
        err(f"slip: after_held_s must be a number of s in (0, {MAX_SLIP_AFTER:g}], got {after!r}")
    return oid, float(after), by


def _fill(container: PlacedObject, contents, seed: int, err, where: str) -> list[PlacedObject]:
    """The loose items of `contents` in `container`'s cavity: a square grid per layer, layers from
    the floor up, each item turned and nudged by the scene's seed. They are not checked for
    overlap with their container: they lie in it."""
    if not isinstance(contents, dict):
        err(f"{where}: contents must be a mapping {{type, count, variant}}, got {contents!r}")
    unknown = set(contents) - CONTENTS_KEYS
    if unknown:
        err(f"{where}: contents: unknown key(s) {sorted(unknown)} (allowed: {sorted(CONTENTS_KEYS)})")
    cav = container.spec.cavity
    if cav is None:
        err(f"{where}: contents need a container, and a {container.type} has no cavity")
    itype = contents.get("type")
    if itype not in objlib.item_types():
        err(f"{where}: contents: unknown item type {itype!r} (known: {', '.join(objlib.item_types())})")
    count = contents.get("count")
    if not isinstance(count, int) or isinstance(count, bool) or not 1 <= count <= MAX_CONTENTS:
        err(f"{where}: contents: count must be an integer in 1..{MAX_CONTENTS}, got {count!r}")
    variant = contents.get("variant", 0)
    r = cav.radius - ITEM_SPACING / 2
    n = int(r // ITEM_SPACING)
    cells = [(i * ITEM_SPACING, j * ITEM_SPACING) for i in range(-n, n + 1) for j in range(-n, n + 1)
             if math.hypot(i, j) * ITEM_SPACING <= r]
    layers = -(-count // len(cells))
    if layers * ITEM_LAYER > cav.rim_z - cav.floor_z:
        err(f"{where}: contents: {count} {itype}s do not fit in its cavity ({len(cells)} a layer, "
            f"{int((cav.rim_z - cav.floor_z) // ITEM_LAYER)} layers)")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 11])
    c, s = math.cos(container.yaw), math.sin(container.yaw)
    items = []
    for k in range(count):
        layer, cell = divmod(k, len(cells))
        dx, dy = cells[cell]
        # the cell in the container's body frame, then on the table
        bx = cav.centre[0] + dx + rng.uniform(-1e-3, 1e-3)
        by = cav.centre[1] + dy + rng.uniform(-1e-3, 1e-3)
        x = container.xyz[0] + c * bx - s * by
        y = container.xyz[1] + s * bx + c * by
        # z: the floor's height above the table, plus the layer and a millimetre to drop
        z = container.xyz[2] + container.spec.rest_height + cav.floor_z + layer * ITEM_LAYER + 0.001
        try:
            spec = objlib.build_item(itype, variant, seed * 1000 + k if seed else 0)
        except ValueError as e:
            err(f"{where}: contents: {e}")
        items.append(PlacedObject(f"{container.id}_{itype}_{k}", itype, variant, (x, y, z),
                                  float(rng.uniform(-math.pi, math.pi)), spec))
    return items


def _point_rect_distance(p: np.ndarray, corners: np.ndarray) -> float:
    """Distance from point p to a convex quad (0 when inside)."""
    inside = True
    dmin = math.inf
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        e = b - a
        t = float(np.clip(np.dot(p - a, e) / np.dot(e, e), 0.0, 1.0))
        dmin = min(dmin, float(np.linalg.norm(p - (a + t * e))))
        cross = e[0] * (p - a)[1] - e[1] * (p - a)[0]
        if cross < 0:
            inside = False
    if inside:  # counter-clockwise corners: all crosses >= 0 means inside
        return 0.0
    return dmin


def load_scene(path: str | Path, seed_override: int | None = None) -> Scene:
    p = Path(path)
    if not p.is_file():
        raise SceneError(f"scene {p}: file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise SceneError(f"scene {p}: not valid YAML: {e}") from e
    return parse_scene(data, str(p), seed_override)
