"""The facts the bridge needs from the robot URDF: joints (type, limits, mimic) and link colours."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path


class UrdfError(Exception):
    """The URDF is missing, unparseable or lacks something the bridge needs."""


@dataclass(frozen=True)
class JointInfo:
    name: str
    type: str  # revolute | prismatic | continuous | fixed
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    effort: float
    mimic_of: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0


@dataclass(frozen=True)
class UrdfInfo:
    path: Path
    robot_name: str
    links: tuple[str, ...]
    joints: dict[str, JointInfo]
    link_rgba: dict[str, tuple[float, float, float, float]] = field(default_factory=dict)

    def movable_joints(self) -> list[JointInfo]:
        return [j for j in self.joints.values() if j.type != "fixed"]


def _floats(text: str | None, n: int, what: str) -> tuple[float, ...]:
    if text is None:
        raise UrdfError(f"missing {what}")
    vals = tuple(float(v) for v in text.split())
    if len(vals) != n:
        raise UrdfError(f"{what}: expected {n} numbers, got {text!r}")
    return vals


def load_urdf(path: str | Path) -> UrdfInfo:
    """Parse the URDF at ``path``. Raises :class:`UrdfError` with the file name on any problem."""
    p = Path(path)
    if not p.is_file():
        raise UrdfError(f"URDF file not found: {p}")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise UrdfError(f"URDF {p} is not valid XML: {e}") from e
    if root.tag != "robot":
        raise UrdfError(f"URDF {p}: root element is <{root.tag}>, expected <robot>")
    try:
        materials: dict[str, tuple[float, float, float, float]] = {}
        for m in root.findall("material"):
            c = m.find("color")
            if c is not None and m.get("name"):
                materials[m.get("name")] = _floats(c.get("rgba"), 4, f"material {m.get('name')} rgba")
        links = []
        link_rgba = {}
        for link in root.findall("link"):
            name = link.get("name")
            if not name:
                raise UrdfError("a <link> without a name")
            links.append(name)
            mat = link.find("visual/material")
            if mat is not None:
                c = mat.find("color")
                if c is not None:
                    link_rgba[name] = _floats(c.get("rgba"), 4, f"link {name} colour")
                elif mat.get("name") in materials:
                    link_rgba[name] = materials[mat.get("name")]
        joints = {}
        for j in root.findall("joint"):
            name, jtype = j.get("name"), j.get("type")
            if not name or not jtype:
                raise UrdfError("a <joint> without name or type")
            parent = j.find("parent")
            child = j.find("child")
            if parent is None or child is None:
                raise UrdfError(f"joint {name}: missing parent or child")
            lim = j.find("limit")
            lower, upper, vel, eff = -math.inf, math.inf, math.inf, math.inf
            if lim is not None:
                lower = float(lim.get("lower", "0"))
                upper = float(lim.get("upper", "0"))
                vel = float(lim.get("velocity", "inf"))
                eff = float(lim.get("effort", "inf"))
            elif jtype in ("revolute", "prismatic"):
                raise UrdfError(f"joint {name}: {jtype} joint without <limit>")
            if jtype == "continuous":
                lower, upper = -math.inf, math.inf
            mimic = j.find("mimic")
            joints[name] = JointInfo(
                name=name, type=jtype, parent=parent.get("link"), child=child.get("link"),
                lower=lower, upper=upper, velocity=vel, effort=eff,
                mimic_of=mimic.get("joint") if mimic is not None else None,
                mimic_multiplier=float(mimic.get("multiplier", "1")) if mimic is not None else 1.0,
                mimic_offset=float(mimic.get("offset", "0")) if mimic is not None else 0.0,
            )
    except (ValueError, TypeError) as e:
        raise UrdfError(f"URDF {p}: bad number: {e}") from e
    except UrdfError as e:
        raise UrdfError(f"URDF {p}: {e}") from e
    return UrdfInfo(path=p, robot_name=root.get("name", ""), links=tuple(links), joints=joints,
                    link_rgba=link_rgba)
