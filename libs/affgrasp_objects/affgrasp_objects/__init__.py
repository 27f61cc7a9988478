"""Procedural object library: tools, targets and distractors built from MuJoCo primitives.

Every geom carries a part label. Tools have a ``grasp`` part (the handle) and a functional part
named after the tool's affordance (cut, scoop, stick, pound, support, screw, contain). Targets are
labelled ``target`` and distractors ``distractor``.

Body frame of every object: origin at the centre of its bounding box (resting upright, z up), so
the lowest point is at z = -rest_height; tools lie with their long axis along +x, the handle at -x
and the functional part at +x. Sizes in metres, masses in kilograms.

A package of its own, with numpy only: the sim bridge builds its scenes from it, and the training
packages (the GAT's data, the target classifier, the egocentric clips) render the same objects.

    python -m affgrasp_objects --list          # types, parts, affordances, variants
    python -m affgrasp_objects --describe knife --variant 1
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

# The affordance vocabulary (the paper's release): every tool has `grasp` plus one functional part.
AFFORDANCES = ("grasp", "cut", "scoop", "pound", "support", "screw", "contain", "stick")
TOOL_AFFORDANCE = {
    "knife": "cut", "scissors": "cut",
    "spoon": "scoop", "ladle": "scoop",
    "fork": "stick",
    "hammer": "pound",
    "spatula": "support", "shovel": "support", "trowel": "support",
    "screwdriver": "screw",
    "pan": "contain", "cup": "contain",
}
TARGET_LABEL = "target"
DISTRACTOR_LABEL = "distractor"

_Q_ID = (1.0, 0.0, 0.0, 0.0)
_S = math.sqrt(0.5)
Q_ALONG_X = (_S, 0.0, _S, 0.0)  # turns a geom's local z axis onto body x
Q_ALONG_Y = (_S, -_S, 0.0, 0.0)  # turns a geom's local z axis onto body y


class UnknownObjectType(ValueError):
    pass


@dataclass(frozen=True)
class GeomSpec:
    """One primitive. ``size`` uses MuJoCo's conventions (half sizes; radius, half length)."""
    part: str
    type: str  # box | capsule | cylinder | ellipsoid | sphere
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    mass: float
    quat: tuple[float, float, float, float] = _Q_ID
    # sliding friction of this geom's contacts where it is not the cell's default: a smooth
    # metal blade (the sim gives such a geom's own value precedence over the other geom's)
    friction: float | None = None


@dataclass(frozen=True)
class ObjectSpec:
    type: str
    variant: int
    category: str  # tool | target | distractor | item (a loose item a scene fills into a container)
    affordance: str | None  # functional affordance of a tool, None otherwise
    geoms: tuple[GeomSpec, ...]
    # the open inside of a container (cup, pan, ladle, bowl), body frame; None for the others
    cavity: "Cavity | None" = None

    @property
    def mass(self) -> float:
        return float(sum(g.mass for g in self.geoms))

    def parts(self) -> list[str]:
        """Part labels, `grasp` first."""
        out: list[str] = []
        for g in self.geoms:
            if g.part not in out:
                out.append(g.part)
        return sorted(out, key=lambda p: p != "grasp")

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (lo, hi) of all geoms in the body frame."""
        los, his = zip(*(geom_aabb(g) for g in self.geoms))
        return np.min(los, axis=0), np.max(his, axis=0)

    @property
    def rest_height(self) -> float:
        """Height of the body origin above the table when the object rests on it."""
        return float(-self.aabb()[0][2])

    def footprint_radius(self) -> float:
        """Radius of the smallest origin-centred circle holding the footprint (for reach/table checks)."""
        r = 0.0
        for g in self.geoms:
            lo, hi = geom_aabb(g)
            for x in (lo[0], hi[0]):
                for y in (lo[1], hi[1]):
                    r = max(r, math.hypot(x, y))
        return r


@dataclass(frozen=True)
class Cavity:
    """The open inside of a container: a vertical cylinder of radius ``radius`` about the axis
    through ``centre`` (x, y), from its floor's top ``floor_z`` up to its rim ``rim_z`` (body
    frame). Loose items are filled into it, and the judge counts what lies in it."""
    centre: tuple[float, float]
    radius: float
    floor_z: float
    rim_z: float

    def shifted(self, off) -> "Cavity":
        return Cavity((self.centre[0] - float(off[0]), self.centre[1] - float(off[1])), self.radius,
                      self.floor_z - float(off[2]), self.rim_z - float(off[2]))

    def holds(self, p_body, margin: float = 0.0) -> bool:
        """Whether a point (body frame) lies inside, ``margin`` m above the rim included."""
        x, y, z = (float(v) for v in p_body)
        return (math.hypot(x - self.centre[0], y - self.centre[1]) <= self.radius
                and self.floor_z - 0.002 <= z <= self.rim_z + margin)


# ---------------------------------------------------------------------------------------------
# Geometry helpers

def _rotmat(q) -> np.ndarray:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def geom_support(g: GeomSpec, direction) -> float:
    """max over the geom of <p, direction> (direction in the body frame)."""
    d = np.asarray(direction, dtype=float)
    R = _rotmat(g.quat)
    dl = R.T @ d  # the direction in the geom frame
    c = float(np.dot(np.asarray(g.pos), d))
    s = g.size
    if g.type == "box":
        return c + float(np.dot(np.abs(dl), s[:3]))
    if g.type == "sphere":
        return c + s[0] * float(np.linalg.norm(dl))
    if g.type == "capsule":
        return c + s[1] * abs(dl[2]) + s[0] * float(np.linalg.norm(dl))
    if g.type == "cylinder":
        return c + s[1] * abs(dl[2]) + s[0] * math.hypot(dl[0], dl[1])
    if g.type == "ellipsoid":
        return c + float(np.linalg.norm(np.asarray(s[:3]) * dl))
    raise ValueError(f"unsupported geom type {g.type}")


def geom_aabb(g: GeomSpec) -> tuple[np.ndarray, np.ndarray]:
    e = np.eye(3)
    hi = np.array([geom_support(g, e[i]) for i in range(3)])
    lo = np.array([-geom_support(g, -e[i]) for i in range(3)])
    return lo, hi


def _box(part, half, pos, rgba, mass, quat=_Q_ID):
    return GeomSpec(part, "box", tuple(half), tuple(pos), tuple(rgba), mass, tuple(quat))


def _cyl(part, r, half_len, pos, rgba, mass, quat=_Q_ID):
    return GeomSpec(part, "cylinder", (r, half_len), tuple(pos), tuple(rgba), mass, tuple(quat))


def _cap(part, r, half_len, pos, rgba, mass, quat=_Q_ID):
    return GeomSpec(part, "capsule", (r, half_len), tuple(pos), tuple(rgba), mass, tuple(quat))


def _ell(part, radii, pos, rgba, mass, quat=_Q_ID):
    return GeomSpec(part, "ellipsoid", tuple(radii), tuple(pos), tuple(rgba), mass, tuple(quat))


def _sph(part, r, pos, rgba, mass):
    return GeomSpec(part, "sphere", (r,), tuple(pos), tuple(rgba), mass)


def _yaw_quat(a: float):
    return (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2))


def _along(yaw: float):
    """Turns a geom's local z axis onto the horizontal direction at `yaw` from body x."""
    c, s = math.cos(yaw / 2), math.sin(yaw / 2)
    return (c * _S, -s * _S, c * _S, s * _S)


def _ring(part, radius, thickness, z0, height, n, rgba, mass, center=(0.0, 0.0)):
    """A cylindrical wall of ``n`` boxes (outer radius ``radius``) from z0 to z0 + height."""
    out = []
    rc = radius - thickness / 2
    half_len = rc * math.tan(math.pi / n) + thickness / 2
    for i in range(n):
        a = 2 * math.pi * i / n
        out.append(_box(part, (thickness / 2, half_len, height / 2),
                        (center[0] + rc * math.cos(a), center[1] + rc * math.sin(a), z0 + height / 2),
                        rgba, mass / n, _yaw_quat(a)))
    return out


def _bar(part, length, width, height, x0, rgba, mass, z0=0.0, y=0.0):
    """A box along x from x0 to x0 + length, bottom at z0."""
    return _box(part, (length / 2, width / 2, height / 2), (x0 + length / 2, y, z0 + height / 2), rgba, mass)


def _handle(length, width, height, rgba, mass, x_end=0.0, z0=0.0):
    """The graspable handle: a box along -x ending at x_end (the functional part starts there)."""
    return _bar("grasp", length, width, height, x_end - length, rgba, mass, z0=z0)


# Colours
STEEL = (0.72, 0.74, 0.78, 1.0)
DARK_STEEL = (0.45, 0.47, 0.50, 1.0)
HANDLE_COLOURS = [
    (0.08, 0.08, 0.08, 1.0),  # black plastic
    (0.55, 0.33, 0.16, 1.0),  # wood
    (0.80, 0.10, 0.10, 1.0),  # red plastic
    (0.10, 0.35, 0.80, 1.0),  # blue plastic
    (0.95, 0.75, 0.10, 1.0),  # yellow plastic
    (0.15, 0.60, 0.25, 1.0),  # green plastic
]


def _handle_colour(variant: int, offset: int = 0):
    return HANDLE_COLOURS[(variant + offset) % len(HANDLE_COLOURS)]


# ---------------------------------------------------------------------------------------------
# Tools. Each builder takes (variant, s) where s scales lengths (1.0 nominal) and returns geoms,
# or for a container (geoms, its Cavity) in the same coordinates.

def _knife(v, s):
    hl, bl, bw, ht = [(0.11, 0.12, 0.025, 0.025), (0.10, 0.10, 0.021, 0.025), (0.12, 0.14, 0.030, 0.027),
                      (0.105, 0.125, 0.027, 0.026)][v]
    hl, bl = hl * s, bl * s
    c = _handle_colour(v)
    return [
        _handle(hl, 0.022, ht, c, 0.07),
        # the blade lies flat on the table, flush with the handle's bottom, and narrows to a tip
        _bar("cut", bl * 0.8, bw, 0.003, 0.0, STEEL, 0.03),
        _box("cut", (bl * 0.1, bw * 0.3, 0.0015), (bl * 0.9, -bw * 0.2, 0.0015), STEEL, 0.005),
    ]


def _fork(v, s):
    hl, nl, tl, nt = [(0.11, 0.035, 0.04, 4), (0.10, 0.03, 0.035, 3), (0.12, 0.04, 0.045, 4), (0.115, 0.032, 0.042, 5)][v]
    hl = hl * s
    c = _handle_colour(v, 1)
    g = [_handle(hl, 0.022, 0.025, c, 0.05),
         _bar("stick", nl, 0.010, 0.003, 0.0, STEEL, 0.006),
         _bar("stick", 0.012, 0.026, 0.003, nl, STEEL, 0.004)]
    for i in range(nt):
        y = -0.0115 + 0.023 * i / (nt - 1)
        g.append(_bar("stick", tl, 0.003, 0.003, nl + 0.012, STEEL, 0.002, y=y))
    return g


def _spoon(v, s):
    hl, nl, br = [(0.11, 0.03, (0.03, 0.021)), (0.10, 0.025, (0.025, 0.018)), (0.12, 0.035, (0.035, 0.025)),
                  (0.105, 0.028, (0.032, 0.024))][v]
    hl = hl * s
    c = _handle_colour(v, 2)
    return [_handle(hl, 0.022, 0.025, c, 0.05),
            _bar("scoop", nl, 0.010, 0.004, 0.0, STEEL, 0.006),
            _ell("scoop", (br[0], br[1], 0.007), (nl + br[0] * 0.95, 0.0, 0.007), STEEL, 0.02)]


def _ladle(v, s):
    hl, nl, r, h = [(0.16, 0.05, 0.042, 0.035), (0.14, 0.04, 0.036, 0.03), (0.18, 0.05, 0.048, 0.04),
                    (0.15, 0.045, 0.040, 0.045)][v]
    hl = hl * s
    c = _handle_colour(v, 3)
    cx = nl + r
    g = [_handle(hl, 0.022, 0.025, c, 0.05),
         _bar("scoop", nl, 0.012, 0.005, 0.0, STEEL, 0.01, z0=0.01),
         _cyl("scoop", r - 0.002, 0.002, (cx, 0.0, 0.002), STEEL, 0.02)]
    g += _ring("scoop", r, 0.003, 0.0, h, 12, STEEL, 0.04, center=(cx, 0.0))
    return g, Cavity((cx, 0.0), r - 0.003, 0.004, h)


# A smooth metal blade: what a blade slides under lies on it with less friction than on the table,
# so the blade goes under a pancake rather than pushing it along.
BLADE_FRICTION = 0.6


def _slick(geoms):
    """The geoms with the blade's friction on the `support` part."""
    return [replace(g, friction=BLADE_FRICTION) if g.part == "support" else g for g in geoms]


def _spatula(v, s):
    hl, nl, bl, bw = [(0.12, 0.04, 0.09, 0.07), (0.11, 0.035, 0.08, 0.06), (0.13, 0.045, 0.10, 0.08),
                      (0.115, 0.04, 0.085, 0.075)][v]
    hl = hl * s
    c = _handle_colour(v, 4)
    return _slick([_handle(hl, 0.022, 0.025, c, 0.05),
                   _bar("support", nl, 0.012, 0.003, 0.0, DARK_STEEL, 0.008),
                   _bar("support", bl, bw, 0.003, nl, DARK_STEEL, 0.03)])


def _shovel(v, s):
    hl, nl, bl, bw = [(0.12, 0.05, 0.12, 0.09), (0.11, 0.04, 0.10, 0.08), (0.13, 0.06, 0.13, 0.085),
                      (0.115, 0.045, 0.11, 0.095)][v]
    hl = hl * s
    c = _handle_colour(v, 5)
    metal = [(0.20, 0.30, 0.20, 1.0), DARK_STEEL, (0.55, 0.15, 0.10, 1.0), (0.15, 0.25, 0.45, 1.0)][v]
    return _slick([_handle(hl, 0.026, 0.028, c, 0.08),
                   _bar("support", nl, 0.014, 0.006, 0.0, metal, 0.02),
                   _bar("support", bl, bw, 0.003, nl, metal, 0.06),
                   _bar("support", bl, 0.004, 0.018, nl, metal, 0.01, y=bw / 2 - 0.002),
                   _bar("support", bl, 0.004, 0.018, nl, metal, 0.01, y=-bw / 2 + 0.002)])


def _trowel(v, s):
    hl, nl, bl, bw = [(0.11, 0.05, 0.07, 0.07), (0.10, 0.045, 0.06, 0.06), (0.12, 0.05, 0.08, 0.08),
                      (0.105, 0.048, 0.075, 0.065)][v]
    hl = hl * s
    c = _handle_colour(v, 0)
    side = bw / (2 * math.sqrt(2)) * 1.0
    return _slick([_handle(hl, 0.024, 0.026, c, 0.07),
                   _bar("support", nl, 0.012, 0.006, 0.0, DARK_STEEL, 0.015),
                   _bar("support", bl, bw, 0.003, nl, STEEL, 0.04),
                   # the pointed tip: a square turned 45 degrees
                   _box("support", (side, side, 0.0015), (nl + bl, 0.0, 0.0015), STEEL, 0.015,
                        _yaw_quat(math.pi / 4))])


def _screwdriver(v, s):
    hl, sl, r = [(0.10, 0.10, 0.003), (0.09, 0.08, 0.0025), (0.11, 0.12, 0.0035), (0.095, 0.11, 0.003)][v]
    hl, sl = hl * s, sl * s
    c = _handle_colour(v, 2)
    h = 0.026
    return [_handle(hl, 0.026, h, c, 0.08),
            _cyl("screw", r, sl / 2, (sl / 2, 0.0, h / 2), STEEL, 0.02, Q_ALONG_X),
            _box("screw", (0.004, 0.0035, 0.001), (sl + 0.003, 0.0, h / 2), STEEL, 0.001)]


def _hammer(v, s):
    hl, hw, head_len, head_h, head_m = [(0.24, 0.024, 0.11, 0.032, 0.25), (0.21, 0.024, 0.09, 0.03, 0.2),
                                        (0.27, 0.026, 0.12, 0.034, 0.3), (0.23, 0.025, 0.10, 0.036, 0.28)][v]
    hl = hl * s
    c = _handle_colour(v, 1)
    return [_handle(hl, hw, 0.027, c, 0.10),
            _box("pound", (0.017, head_len / 2, head_h / 2), (0.017, 0.0, head_h / 2), DARK_STEEL, head_m),
            # the striking face, a short cylinder on the +y end of the head
            _cyl("pound", head_h / 2 * 0.9, 0.006, (0.017, head_len / 2 + 0.006, head_h / 2), DARK_STEEL,
                 0.02, Q_ALONG_Y)]


def _scissors(v, s):
    hl, bl, hw = [(0.07, 0.09, 0.018), (0.06, 0.08, 0.016), (0.075, 0.11, 0.02), (0.065, 0.10, 0.017)][v]
    bl = bl * s
    c = _handle_colour(v, 3)
    gap = 0.006
    y = gap / 2 + hw / 2
    return [_bar("grasp", hl, hw, 0.025, -hl, c, 0.03, y=y),
            _bar("grasp", hl, hw, 0.025, -hl, c, 0.03, y=-y),
            _cyl("cut", 0.006, 0.003, (0.004, 0.0, 0.009), DARK_STEEL, 0.004),
            _box("cut", (bl / 2, 0.006, 0.0015), (bl / 2, 0.004, 0.0015), STEEL, 0.01, _yaw_quat(-0.04)),
            _box("cut", (bl / 2, 0.006, 0.0015), (bl / 2, -0.004, 0.0045), STEEL, 0.01, _yaw_quat(0.04))]


def _pan(v, s):
    r, h, hl = [(0.10, 0.035, 0.15), (0.085, 0.03, 0.13), (0.12, 0.04, 0.16), (0.095, 0.033, 0.14)][v]
    c = _handle_colour(v, 0)
    metal = [(0.20, 0.20, 0.22, 1.0), (0.60, 0.35, 0.20, 1.0), STEEL, (0.15, 0.12, 0.10, 1.0)][v]
    g = [_cyl("contain", r - 0.003, 0.002, (0.0, 0.0, 0.002), metal, 0.12)]
    g += _ring("contain", r, 0.004, 0.0, h, 20, metal, 0.10)
    # the handle leaves the rim at mid-height, raised above the table: easy to close fingers around
    g.append(_handle(hl * s, 0.024, 0.025, c, 0.06, x_end=-r + 0.003, z0=0.012))
    return g, Cavity((0.0, 0.0), r - 0.004, 0.004, h)


def _cup(v, s):
    r, h = [(0.040, 0.090), (0.036, 0.080), (0.044, 0.100), (0.038, 0.085)][v]
    h = h * s
    col = [(0.95, 0.95, 0.92, 1.0), (0.20, 0.45, 0.75, 1.0), (0.85, 0.30, 0.20, 1.0), (0.30, 0.65, 0.40, 1.0)][v]
    g = [_cyl("contain", r - 0.003, 0.003, (0.0, 0.0, 0.003), col, 0.05)]
    g += _ring("contain", r, 0.005, 0.0, h, 14, col, 0.12)
    # the handle: a loop on +x, 12 mm thick, its bottom above the table
    t, reach = 0.012, 0.028
    zlo, zhi = 0.018, h - 0.012
    g += [_box("grasp", (reach / 2, t / 2, t / 2), (r + reach / 2 - 0.003, 0.0, zlo), col, 0.01),
          _box("grasp", (reach / 2, t / 2, t / 2), (r + reach / 2 - 0.003, 0.0, zhi), col, 0.01),
          _box("grasp", (t / 2, t / 2, (zhi - zlo) / 2 + t / 2), (r + reach - 0.003, 0.0, (zlo + zhi) / 2), col,
               0.01)]
    return g, Cavity((0.0, 0.0), r - 0.005, 0.006, h)


# ---------------------------------------------------------------------------------------------
# Targets and distractors

def _cake(v, s):
    r, h = [(0.08, 0.06), (0.07, 0.05), (0.09, 0.07)][v]
    r *= s
    sponge = [(0.85, 0.65, 0.35, 1.0), (0.35, 0.18, 0.10, 1.0), (0.95, 0.85, 0.60, 1.0)][v]
    icing = [(0.98, 0.95, 0.95, 1.0), (0.90, 0.45, 0.60, 1.0), (0.40, 0.22, 0.12, 1.0)][v]
    return [_cyl("target", r + 0.02, 0.003, (0.0, 0.0, 0.003), (0.95, 0.95, 0.97, 1.0), 0.15),  # plate
            _cyl("target", r, h / 2, (0.0, 0.0, 0.006 + h / 2), sponge, 0.4),
            _cyl("target", r + 0.002, 0.004, (0.0, 0.0, 0.006 + h + 0.002), icing, 0.05)]


def _bowl(v, s):
    r, h = [(0.07, 0.06), (0.06, 0.05), (0.08, 0.065)][v]
    col = [(0.90, 0.90, 0.85, 1.0), (0.30, 0.55, 0.35, 1.0), (0.75, 0.55, 0.30, 1.0)][v]
    # the floor reaches the wall: what falls in stays on it (a gap at the table let a bean wedge
    # under the floor and tip the bowl)
    g = [_cyl("target", r - 0.004, 0.004, (0.0, 0.0, 0.004), col, 0.1)]
    g += _ring("target", r, 0.005, 0.004, h - 0.004, 16, col, 0.2)
    return g, Cavity((0.0, 0.0), r - 0.005, 0.008, h)


def _board_with_nail(v, s):
    bx, by, bz = [(0.16, 0.10, 0.02), (0.14, 0.09, 0.025), (0.18, 0.12, 0.02)][v]
    wood = [(0.76, 0.60, 0.40, 1.0), (0.60, 0.42, 0.25, 1.0), (0.85, 0.72, 0.50, 1.0)][v]
    nail_len = 0.035
    return [_box("target", (bx / 2, by / 2, bz / 2), (0.0, 0.0, bz / 2), wood, 0.3),
            _cyl("target", 0.002, nail_len / 2, (0.0, 0.0, bz + nail_len / 2 - 0.01), DARK_STEEL, 0.004),
            _cyl("target", 0.006, 0.001, (0.0, 0.0, bz + nail_len - 0.01 + 0.001), DARK_STEEL, 0.002)]


def _loaf(v, s):
    lx, ly, lz = [(0.20, 0.10, 0.05), (0.16, 0.09, 0.045), (0.24, 0.11, 0.05)][v]
    lx *= s
    crust = [(0.72, 0.45, 0.20, 1.0), (0.55, 0.32, 0.15, 1.0), (0.85, 0.62, 0.35, 1.0)][v]
    return [_box("target", (lx / 2, ly / 2, lz / 2), (0.0, 0.0, lz / 2), crust, 0.3),
            _ell("target", (lx / 2, ly / 2, 0.03), (0.0, 0.0, lz), crust, 0.1)]


def _pancake(v, s):
    """A pancake (variants 0, 1) or a cookie (variant 2) lying flat: an ellipsoid, so a blade
    slid at it along the table meets its curved underside and lifts it onto itself."""
    r, h = [(0.045, 0.010), (0.04, 0.009), (0.035, 0.010)][v]
    col = [(0.88, 0.66, 0.32, 1.0), (0.80, 0.55, 0.25, 1.0), (0.62, 0.40, 0.20, 1.0)][v]
    return [_ell("target", (r * s, r * s, h / 2), (0.0, 0.0, h / 2), col, 0.03)]


def _block(v, s):
    size = [(0.04, 0.04, 0.06), (0.05, 0.05, 0.05), (0.03, 0.06, 0.04)][v]
    col = [(0.90, 0.20, 0.20, 1.0), (0.20, 0.70, 0.30, 1.0), (0.95, 0.80, 0.20, 1.0)][v]
    return [_box("distractor", tuple(x / 2 for x in size), (0.0, 0.0, size[2] / 2), col, 0.1)]


def _ball(v, s):
    r = [0.033, 0.025, 0.04][v]
    col = [(0.95, 0.50, 0.10, 1.0), (0.85, 0.90, 0.20, 1.0), (0.20, 0.40, 0.90, 1.0)][v]
    return [_sph("distractor", r, (0.0, 0.0, r), col, 0.06)]


def _bottle(v, s):
    r, h = [(0.035, 0.17), (0.03, 0.15), (0.04, 0.20)][v]
    col = [(0.20, 0.60, 0.30, 0.9), (0.75, 0.85, 0.95, 0.9), (0.55, 0.25, 0.10, 0.9)][v]
    return [_cyl("distractor", r, h / 2, (0.0, 0.0, h / 2), col, 0.25),
            _cyl("distractor", 0.013, 0.02, (0.0, 0.0, h + 0.02), col, 0.02),
            _cyl("distractor", 0.015, 0.007, (0.0, 0.0, h + 0.047), (0.9, 0.9, 0.9, 1.0), 0.005)]


def _hand(v, s):
    """A person's open right hand, palm up, the forearm toward -x: the fingers along +x, the
    thumb at +y. Kinematic (a person holds it where they want): the sim's person moves it."""
    skin = [(0.87, 0.70, 0.58, 1.0), (0.55, 0.38, 0.27, 1.0), (0.96, 0.82, 0.72, 1.0)][v]
    sleeve = [(0.20, 0.30, 0.55, 1.0), (0.60, 0.15, 0.15, 1.0), (0.25, 0.25, 0.25, 1.0)][v]
    pl, pw, pt = 0.09 * s, 0.085, 0.025
    g = [_box("target", (pl / 2, pw / 2, pt / 2), (0.0, 0.0, pt / 2), skin, 0.2),
         _cyl("target", 0.032, 0.06, (-pl / 2 - 0.06, 0.0, 0.032), sleeve, 0.3, Q_ALONG_X)]
    for k, (y, length) in enumerate([(-0.03, 0.06), (-0.01, 0.075), (0.01, 0.08), (0.03, 0.07)]):
        g.append(_cap("target", 0.009, length * s / 2, (pl / 2 + length * s / 2, y, 0.012), skin, 0.01,
                      Q_ALONG_X))
    g.append(_cap("target", 0.011, 0.025, (0.005, pw / 2 + 0.016, 0.013), skin, 0.01, _along(math.pi / 4)))
    return g


def _box_obj(v, s):
    size = [(0.12, 0.08, 0.06), (0.10, 0.10, 0.08), (0.15, 0.06, 0.05)][v]
    col = [(0.70, 0.55, 0.35, 1.0), (0.30, 0.30, 0.80, 1.0), (0.90, 0.90, 0.90, 1.0)][v]
    return [_box("distractor", tuple(x / 2 for x in size), (0.0, 0.0, size[2] / 2), col, 0.15)]


@dataclass(frozen=True)
class TypeInfo:
    type: str
    category: str
    affordance: str | None
    n_variants: int
    builder: Callable[[int, float], list]
    description: str
    # moved by the sim (a mocap body), not by physics: a person's hand
    kinematic: bool = False


_TYPES: dict[str, TypeInfo] = {}


# Tools have a fourth variant (3) that no training set and no model choice uses: AED-sim-2's
# (training/gat_training/datagen/domains.py).
TOOL_VARIANTS = 4


def _reg(name, category, builder, description, n_variants=None, kinematic=False):
    n_variants = n_variants or (TOOL_VARIANTS if category == "tool" else 3)
    aff = TOOL_AFFORDANCE.get(name) if category == "tool" else None
    _TYPES[name] = TypeInfo(name, category, aff, n_variants, builder, description, kinematic)


_reg("knife", "tool", _knife, "kitchen knife, 20-26 cm, flat blade")
_reg("fork", "tool", _fork, "table fork with 3-4 tines")
_reg("spoon", "tool", _spoon, "spoon with a shallow bowl")
_reg("ladle", "tool", _ladle, "ladle with a deep round bowl")
_reg("spatula", "tool", _spatula, "kitchen spatula with a flat blade")
_reg("shovel", "tool", _shovel, "hand shovel with a rimmed blade")
_reg("trowel", "tool", _trowel, "garden trowel with a pointed blade")
_reg("screwdriver", "tool", _screwdriver, "flat screwdriver")
_reg("hammer", "tool", _hammer, "claw-less hammer, 0.3-0.4 kg")
_reg("scissors", "tool", _scissors, "scissors with a chunky two-part handle")
_reg("pan", "tool", _pan, "frying pan with a raised handle")
_reg("cup", "tool", _cup, "mug with a loop handle, upright")
_reg("cake", "target", _cake, "round cake on a plate")
_reg("bowl", "target", _bowl, "open bowl")
_reg("board_with_nail", "target", _board_with_nail, "wooden board with a nail sticking up")
_reg("loaf", "target", _loaf, "loaf of bread")
_reg("hand", "target", _hand, "a person's open hand, palm up, waiting for a tool", kinematic=True)
_reg("pancake", "target", _pancake, "pancake or cookie lying flat, 7-9 cm across, 1 cm thick")
_reg("block", "distractor", _block, "wooden block (variant 0: 4x4x6 cm, 0.1 kg)")
_reg("ball", "distractor", _ball, "ball")
_reg("bottle", "distractor", _bottle, "upright bottle")
_reg("box", "distractor", _box_obj, "cardboard box")


# ---------------------------------------------------------------------------------------------
# Held-out tools: kinds the library lacks, for the generalization trials only. They are not in
# `types()`, so no model is trained on them and the vocabulary does not name them; their parts are
# labelled as the library's are, for the judges.

def _cleaver(v, s):
    """A meat cleaver: a short handle and a wide rectangular blade, its spine in line with the
    handle's top edge."""
    hl, bl, bw = [(0.10, 0.15, 0.075), (0.09, 0.13, 0.065), (0.11, 0.17, 0.085)][v]
    c = _handle_colour(v, 2)
    return [_handle(hl * s, 0.024, 0.026, c, 0.08),
            _bar("cut", bl * s, bw, 0.003, 0.0, STEEL, 0.12, y=-bw / 2 + 0.012)]


def _mallet(v, s):
    """A wooden mallet: a round head lying across the handle's end, the handle along its bottom."""
    hl, r, half = [(0.22, 0.030, 0.055), (0.20, 0.027, 0.05), (0.24, 0.033, 0.06)][v]
    wood = [(0.70, 0.52, 0.32, 1.0), (0.55, 0.38, 0.22, 1.0), (0.82, 0.66, 0.45, 1.0)][v]
    return [_handle(hl * s, 0.024, 0.026, _handle_colour(v, 1), 0.09),
            _cyl("pound", r, half, (r, 0.0, r), wood, 0.25, Q_ALONG_Y)]


def _jug(v, s):
    """A measuring jug: wider and taller than the mug, with a tall loop handle."""
    r, h = [(0.048, 0.105), (0.044, 0.095), (0.052, 0.115)][v]
    h = h * s
    col = [(0.85, 0.88, 0.92, 1.0), (0.35, 0.65, 0.45, 1.0), (0.90, 0.70, 0.25, 1.0)][v]
    g = [_cyl("contain", r - 0.003, 0.003, (0.0, 0.0, 0.003), col, 0.06)]
    g += _ring("contain", r, 0.005, 0.0, h, 16, col, 0.15)
    t, reach = 0.013, 0.032
    zlo, zhi = 0.02, h - 0.014
    g += [_box("grasp", (reach / 2, t / 2, t / 2), (r + reach / 2 - 0.003, 0.0, zlo), col, 0.012),
          _box("grasp", (reach / 2, t / 2, t / 2), (r + reach / 2 - 0.003, 0.0, zhi), col, 0.012),
          _box("grasp", (t / 2, t / 2, (zhi - zlo) / 2 + t / 2), (r + reach - 0.003, 0.0, (zlo + zhi) / 2), col,
               0.012)]
    return g, Cavity((0.0, 0.0), r - 0.005, 0.006, h)


_HELD_OUT: dict[str, TypeInfo] = {}
for _name, _aff, _builder, _desc in [
        ("cleaver", "cut", _cleaver, "meat cleaver with a wide rectangular blade"),
        ("mallet", "pound", _mallet, "wooden mallet with a round head"),
        ("jug", "contain", _jug, "measuring jug with a loop handle, upright")]:
    _HELD_OUT[_name] = TypeInfo(_name, "tool", _aff, 3, _builder, _desc)


def held_out_types() -> list[str]:
    """The held-out tool kinds (generalization trials): outside `types()` and every training set."""
    return list(_HELD_OUT)


# ---------------------------------------------------------------------------------------------
# Loose items: small free bodies a scene fills into a container (`contents`). Not in the object
# library: the detector neither has nor needs classes for them.

ITEM_LABEL = "item"


def _bean(v, s, rng):
    """A dried bean (a chickpea, rather): a ball 9 mm across, 1.5 g."""
    brown = np.array([(0.55, 0.30, 0.12), (0.75, 0.15, 0.12), (0.85, 0.78, 0.62)][v])
    if rng is not None:
        brown = np.clip(brown + rng.uniform(-0.05, 0.05, 3), 0.0, 1.0)
    k = 1.0 if rng is None else float(rng.uniform(0.9, 1.1))
    return [_sph(ITEM_LABEL, 0.0045 * k, (0.0, 0.0, 0.0045 * k), (*(float(c) for c in brown), 1.0),
                 0.0015 * k ** 3)]


_ITEMS: dict[str, Callable] = {"bean": _bean}
ITEM_VARIANTS = 3


def item_types() -> list[str]:
    return list(_ITEMS)


def build_item(item_type: str, variant: int = 0, seed: int = 0) -> ObjectSpec:
    """One loose item; ``seed`` (not 0) varies its size and colour a little."""
    if item_type not in _ITEMS:
        raise UnknownObjectType(f"unknown item type {item_type!r} (known: {', '.join(_ITEMS)})")
    if not isinstance(variant, int) or isinstance(variant, bool) or not 0 <= variant < ITEM_VARIANTS:
        raise ValueError(f"item type {item_type!r}: variant must be an int in 0..{ITEM_VARIANTS - 1}, "
                         f"got {variant!r}")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, variant, 7]) if seed else None
    geoms, _ = _normalise(_ITEMS[item_type](variant, 1.0, rng))
    return ObjectSpec(item_type, variant, ITEM_LABEL, None, tuple(geoms))


def types() -> list[str]:
    return list(_TYPES)


def type_info(obj_type: str) -> TypeInfo:
    """The type's facts, a library type's or a held-out kind's."""
    info = _TYPES.get(obj_type) or _HELD_OUT.get(obj_type)
    if info is None:
        raise UnknownObjectType(f"unknown object type {obj_type!r} (known: {', '.join(_TYPES)}; "
                                f"held out: {', '.join(_HELD_OUT)})")
    return info


def _normalise(geoms: list[GeomSpec]) -> tuple[list[GeomSpec], np.ndarray]:
    """The geoms shifted so the bounding box is centred on the origin, and the shift taken off."""
    lo = np.min([geom_aabb(g)[0] for g in geoms], axis=0)
    hi = np.max([geom_aabb(g)[1] for g in geoms], axis=0)
    off = (lo + hi) / 2
    return [replace(g, pos=tuple(float(v) for v in np.asarray(g.pos) - off)) for g in geoms], off


def _jitter_rgba(rgba, rng):
    r = np.clip(np.asarray(rgba[:3]) + rng.uniform(-0.08, 0.08, 3), 0.0, 1.0)
    return (float(r[0]), float(r[1]), float(r[2]), float(rgba[3]))


def build_object(obj_type: str, variant: int = 0, seed: int = 0) -> ObjectSpec:
    """Build one object. ``seed`` 0 gives the nominal variant; another seed jitters the lengths
    (+-8 %, cross-sections kept so handles stay graspable) and the colours, reproducibly."""
    info = type_info(obj_type)
    if not isinstance(variant, int) or isinstance(variant, bool) or not 0 <= variant < info.n_variants:
        raise ValueError(f"object type {obj_type!r}: variant must be an int in 0..{info.n_variants - 1}, "
                         f"got {variant!r}")
    if seed:
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, variant, sum(map(ord, obj_type))])
        scale = float(rng.uniform(0.92, 1.08))
    else:
        rng, scale = None, 1.0
    built = info.builder(variant, scale)
    geoms, cavity = built if isinstance(built, tuple) else (built, None)
    if rng is not None:
        geoms = [replace(g, rgba=_jitter_rgba(g.rgba, rng), mass=g.mass * scale) for g in geoms]
    geoms, off = _normalise(geoms)
    return ObjectSpec(obj_type, variant, info.category, info.affordance, tuple(geoms),
                      None if cavity is None else cavity.shifted(off))


def library() -> list[dict]:
    """Every object type with its category, parts, affordances and number of variants."""
    out = []
    for name, info in _TYPES.items():
        spec = build_object(name, 0)
        parts = spec.parts()
        out.append({
            "type": name,
            "category": info.category,
            "affordance": info.affordance,  # functional affordance (tools only)
            "affordances": [p for p in parts if p in AFFORDANCES],
            "parts": parts,
            "n_variants": info.n_variants,
            "description": info.description,
        })
    return out


def describe_parts(spec: ObjectSpec, instance_id: str | None = None) -> dict:
    """The parts of an instance in its body frame: per part, its geoms (with their MuJoCo names when
    ``instance_id`` is given), bounding box and mass-weighted centroid."""
    parts: dict[str, dict] = {}
    counters: dict[str, int] = {}
    for g in spec.geoms:
        k = counters.get(g.part, 0)
        counters[g.part] = k + 1
        lo, hi = geom_aabb(g)
        p = parts.setdefault(g.part, {"geoms": [], "aabb_min": lo.copy(), "aabb_max": hi.copy(),
                                      "_m": 0.0, "_mx": np.zeros(3)})
        p["geoms"].append({
            "name": geom_name(instance_id, g.part, k) if instance_id else f"{g.part}/{k}",
            "type": g.type, "size": list(g.size), "pos": list(g.pos), "quat_wxyz": list(g.quat),
            "mass": g.mass,
        })
        p["aabb_min"] = np.minimum(p["aabb_min"], lo)
        p["aabb_max"] = np.maximum(p["aabb_max"], hi)
        p["_m"] += g.mass
        p["_mx"] += g.mass * np.asarray(g.pos)
    for p in parts.values():
        m, mx = p.pop("_m"), p.pop("_mx")
        p["centroid"] = (mx / m).tolist() if m > 0 else ((p["aabb_min"] + p["aabb_max"]) / 2).tolist()
        p["aabb_min"] = p["aabb_min"].tolist()
        p["aabb_max"] = p["aabb_max"].tolist()
    lo, hi = spec.aabb()
    return {"type": spec.type, "variant": spec.variant, "category": spec.category,
            "affordance": spec.affordance, "mass": spec.mass, "rest_height": spec.rest_height,
            "aabb_min": lo.tolist(), "aabb_max": hi.tolist(),
            "parts": parts}


def geom_name(instance_id: str, part: str, k: int) -> str:
    return f"{instance_id}/{part}/{k}"


def parse_geom_name(name: str) -> tuple[str, str, int] | None:
    """(instance_id, part, k) for an object geom name, None for anything else."""
    bits = name.split("/")
    if len(bits) != 3 or not bits[2].isdigit():
        return None
    return bits[0], bits[1], int(bits[2])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m affgrasp_objects", description=__doc__.split("\n")[0])
    ap.add_argument("--list", action="store_true", help="list the object types")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")
    ap.add_argument("--describe", metavar="TYPE", help="describe one type's parts in its body frame")
    ap.add_argument("--variant", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    try:
        if a.describe:
            print(json.dumps(describe_parts(build_object(a.describe, a.variant, a.seed), f"{a.describe}_1"),
                             indent=2))
            return 0
        lib = library()
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(lib, indent=2))
        return 0
    print(f"{'type':<16} {'category':<11} {'affordance':<10} {'variants':<8} parts")
    for e in lib:
        print(f"{e['type']:<16} {e['category']:<11} {str(e['affordance'] or '-'):<10} {e['n_variants']:<8} "
              f"{', '.join(e['parts'])}")
    return 0
