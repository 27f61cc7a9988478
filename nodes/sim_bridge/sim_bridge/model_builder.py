"""URDF -> MjSpec: the robot plus actuators, camera, table, floor, lights and scene objects.

The robot comes from the URDF alone (``MjSpec.from_file`` with fixed links kept as bodies); every
thing MuJoCo's URDF import does not give (options, actuators, the gripper mimic, contact
parameters, colours, the camera, the table) is added here in code.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

import affgrasp_objects as objlib
from .rgbd_sensor import extrinsic_offset
from .urdf import UrdfError, UrdfInfo, load_urdf

ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
FINGER_JOINT = "left_finger_joint"
MIMIC_JOINT = "right_finger_joint"
FINGER_LINKS = ("left_finger_link", "right_finger_link")
TCP_LINK = "tcp"
CAMERA_LINK = "camera_optical_frame"
CAMERA_NAME = "cell_camera"
BASE_LINK = "base_link"

# Table top at z = 0 in base_link; x from -0.2 to 0.9 m, y +-0.6 m, 4 cm thick, on legs to the floor.
TABLE_X = (-0.2, 0.9)
TABLE_Y = (-0.6, 0.6)
TABLE_THICKNESS = 0.04
FLOOR_Z = -0.75

# Contact parameters measured to make top grasps hold (shared/notes/platform.md).
PAD_CONTACT = dict(condim=4, friction=(1.5, 0.02, 0.0001), solref=(0.01, 1.0), solimp=(0.95, 0.99, 0.001))
OBJECT_CONTACT = dict(condim=4, friction=(1.0, 0.02, 0.0001))
# Loose items (dried beans on ceramic or steel): their parameters rule their contacts (priority).
# No torsional friction (condim 3): a bean's contacts are a cell's most, and cheaper so. Stiff
# (time constant 4 ms, MuJoCo's default is 20): a 1.5 g bean falling 10 cm sank through a bowl's
# 8 mm floor with the default and wedged under it.
ITEM_CONTACT = dict(condim=3, friction=(0.4, 0.01, 0.0001), priority=2, solref=(0.004, 1.0))

# Collision bits: robot geoms never collide with each other, everything else collides with all.
_ROBOT_CONTYPE, _ROBOT_CONAFF = 2, 1
_WORLD_CONTYPE, _WORLD_CONAFF = 1, 3


@dataclass
class ModelConfig:
    """Tunable physics/actuation settings (each is a node parameter)."""
    timestep: float = 0.002
    # Arm joint servos: position gain (N m/rad), velocity gain (N m s/rad; fed the trajectory's
    # velocity, so it damps without lag) and reflected rotor inertia (kg m^2).
    arm_kp: tuple[float, ...] = (8000.0, 8000.0, 5000.0, 1500.0, 1500.0, 800.0)
    arm_kv: tuple[float, ...] = (400.0, 400.0, 250.0, 40.0, 40.0, 20.0)
    arm_armature: tuple[float, ...] = (0.2, 0.2, 0.1, 0.03, 0.03, 0.02)
    finger_kp: float = 1500.0  # N/m
    finger_kv: float = 20.0  # N s/m
    finger_force: float = 20.0  # N, default actuator force limit (gripper command `effort` overrides)
    camera_fovy_deg: float = 58.0
    camera_width: int = 640
    camera_height: int = 480
    # where the rendering camera sits in the optical frame the URDF gives, [x y z m, roll pitch yaw
    # rad]: a calibration error the cell's nodes are not told of (rgbd_sensor.extrinsic_offset)
    camera_extrinsic_error: tuple[float, ...] = (0.0,) * 6

    def validate(self) -> None:
        for name in ("arm_kp", "arm_kv", "arm_armature"):
            v = getattr(self, name)
            if len(v) != len(ARM_JOINTS) or any((not math.isfinite(x)) or x < 0 for x in v):
                raise ValueError(f"{name} must be {len(ARM_JOINTS)} non-negative numbers, got {list(v)}")
        if not 0 < self.timestep <= 0.01:
            raise ValueError(f"timestep must be in (0, 0.01] s, got {self.timestep}")
        if self.finger_kp <= 0 or self.finger_kv < 0 or self.finger_force <= 0:
            raise ValueError("finger_kp and finger_force must be > 0 and finger_kv >= 0")
        if not 1.0 <= self.camera_fovy_deg <= 170.0:
            raise ValueError(f"camera_fovy_deg must be in [1, 170], got {self.camera_fovy_deg}")
        if not (16 <= self.camera_width <= 4096 and 16 <= self.camera_height <= 4096):
            raise ValueError(f"camera size {self.camera_width}x{self.camera_height} out of range 16..4096")
        extrinsic_offset(self.camera_extrinsic_error)


@dataclass
class BuiltModel:
    """The compiled model and the ids the rest of the bridge needs."""
    model: mujoco.MjModel
    spec: mujoco.MjSpec
    urdf: UrdfInfo
    config: ModelConfig
    arm_qadr: np.ndarray
    arm_dofadr: np.ndarray
    arm_pos_act: np.ndarray
    arm_vel_act: np.ndarray
    finger_qadr: int
    mimic_qadr: int
    finger_dofadr: int
    mimic_dofadr: int
    gripper_act: int
    tcp_body: int
    camera_id: int
    camera_body: int
    link_bodies: dict[str, int]
    finger_geoms: dict[str, set[int]]  # finger link -> its geom ids
    object_bodies: dict[str, int] = field(default_factory=dict)
    object_qadr: dict[str, int] = field(default_factory=dict)
    object_mocap: dict[str, int] = field(default_factory=dict)  # kinematic objects' mocap ids
    object_types: dict[str, str] = field(default_factory=dict)
    object_specs: dict[str, objlib.ObjectSpec] = field(default_factory=dict)
    geom_part: dict[int, tuple[str, str]] = field(default_factory=dict)  # geom id -> (instance, part)

    @property
    def joint_names(self) -> list[str]:
        """The 8 URDF joints reported on /joint_states."""
        return list(ARM_JOINTS) + [FINGER_JOINT, MIMIC_JOINT]

    def geom_name(self, gid: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"geom_{gid}"

    def body_name(self, bid: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body_{bid}"


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def _robot_spec(urdf: UrdfInfo) -> mujoco.MjSpec:
    try:
        spec = mujoco.MjSpec.from_file(str(urdf.path))
    except Exception as e:  # MuJoCo raises ValueError with its own message
        raise UrdfError(f"MuJoCo could not load URDF {urdf.path}: {e}") from e
    spec.compiler.fusestatic = False
    spec.compile()  # the fusestatic flag takes effect at compile; fail early on a bad URDF
    return spec


def check_urdf(urdf: UrdfInfo) -> None:
    """The joints and links the bridge relies on must exist with the expected types."""
    for j in ARM_JOINTS:
        if j not in urdf.joints or urdf.joints[j].type not in ("revolute", "continuous"):
            raise UrdfError(f"URDF {urdf.path}: needs revolute joint {j}")
    for j in (FINGER_JOINT, MIMIC_JOINT):
        if j not in urdf.joints or urdf.joints[j].type != "prismatic":
            raise UrdfError(f"URDF {urdf.path}: needs prismatic joint {j}")
    for link in (TCP_LINK, CAMERA_LINK, BASE_LINK) + FINGER_LINKS:
        if link not in urdf.links:
            raise UrdfError(f"URDF {urdf.path}: needs link {link}")


def build_model(urdf_path: str | Path, placed_objects=(), config: ModelConfig | None = None) -> BuiltModel:
    """Build and compile the cell. ``placed_objects``: :class:`sim_bridge.scene.PlacedObject` items."""
    cfg = config or ModelConfig()
    cfg.validate()
    urdf = load_urdf(urdf_path)
    check_urdf(urdf)
    spec = _robot_spec(urdf)
    spec.modelname = "affgrasp_cell"

    # --- options and visual quality
    opt = spec.option
    opt.timestep = cfg.timestep
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.quality.offsamples = 0  # no MSAA: it smears depth at edges
    spec.visual.global_.offwidth = max(cfg.camera_width, 640)
    spec.visual.global_.offheight = max(cfg.camera_height, 480)
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.30, 0.30, 0.30]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    spec.stat.extent = 2.0
    spec.visual.map.znear = 0.005  # x extent = 1 cm
    spec.visual.map.zfar = 5.0  # x extent = 10 m

    # --- robot: colours, names, collision bits, gravity compensation, pads
    robot_bodies = [b for b in spec.bodies if b.name and b.name in urdf.links]
    for b in robot_bodies:
        rgba = urdf.link_rgba.get(b.name)
        for k, g in enumerate(b.geoms):
            g.name = f"{b.name}/collision/{k}"
            if rgba is not None:
                g.rgba = list(rgba)
            g.contype, g.conaffinity = _ROBOT_CONTYPE, _ROBOT_CONAFF
            if b.name in FINGER_LINKS:
                g.condim = PAD_CONTACT["condim"]
                g.friction = list(PAD_CONTACT["friction"])
                g.solref = list(PAD_CONTACT["solref"])
                g.solimp = list(PAD_CONTACT["solimp"]) + [0.5, 2.0]
                g.priority = 1  # finger-object contacts use the pad parameters as they are
        if b.name != BASE_LINK and b.name != "world":
            b.gravcomp = 1.0

    # --- arm servos: position + velocity actuator per joint, total force clamped to the URDF effort
    for i, jn in enumerate(ARM_JOINTS):
        info = urdf.joints[jn]
        j = spec.joint(jn)
        j.armature = float(cfg.arm_armature[i])
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-info.effort, info.effort]
        a = spec.add_actuator(name=f"{jn}/position", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=float(cfg.arm_kp[i]))
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [info.lower, info.upper]
        v = spec.add_actuator(name=f"{jn}/velocity", target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        v.set_to_velocity(kv=float(cfg.arm_kv[i]))
        v.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        v.ctrlrange = [-1.5 * info.velocity, 1.5 * info.velocity]

    # --- gripper: position servo on the left finger, the right finger follows (URDF mimic)
    finfo = urdf.joints[FINGER_JOINT]
    minfo = urdf.joints[MIMIC_JOINT]
    fj = spec.joint(FINGER_JOINT)
    fj.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
    fj.actfrcrange = [-finfo.effort, finfo.effort]
    ga = spec.add_actuator(name="gripper", target=FINGER_JOINT, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    ga.set_to_position(kp=float(cfg.finger_kp), kv=float(cfg.finger_kv))
    ga.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    # below 0 so that "close" can squeeze at the force limit (see trajectory.gripper_ctrl)
    ga.ctrlrange = [finfo.lower - 0.05, finfo.upper]
    ga.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    ga.forcerange = [-cfg.finger_force, cfg.finger_force]
    mimic_src = minfo.mimic_of or FINGER_JOINT
    # MuJoCo 4's URDF import turns <mimic> into a joint equality; older versions drop it. Use the
    # imported one when it is there (two would over-constrain the fingers), else add it.
    eq = next((e for e in spec.equalities if e.type == mujoco.mjtEq.mjEQ_JOINT and e.name1 == MIMIC_JOINT), None)
    if eq is None:
        eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                               name1=MIMIC_JOINT, name2=mimic_src)
    eq.name = "finger_mimic"
    eq.name2 = mimic_src
    data = np.zeros(mujoco.mjNEQDATA)
    data[0], data[1] = minfo.mimic_offset, minfo.mimic_multiplier
    eq.data = data.tolist()
    eq.solref = [0.005, 1.0]

    # --- camera on the optical frame: MuJoCo cameras look along -z with +y up, REP-103 optical
    #     frames along +z with +y down: a half turn about x; and off by the calibration error.
    cam_body = spec.body(CAMERA_LINK)
    cam_pos, cam_quat = extrinsic_offset(cfg.camera_extrinsic_error)
    cam_body.add_camera(name=CAMERA_NAME, pos=cam_pos, quat=cam_quat, fovy=float(cfg.camera_fovy_deg))

    # --- table, legs, floor, lights
    wb = spec.worldbody
    tx = (TABLE_X[0] + TABLE_X[1]) / 2
    hx, hy = (TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2
    wb.add_geom(name="table/top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[hx, hy, TABLE_THICKNESS / 2],
                pos=[tx, 0.0, -TABLE_THICKNESS / 2], rgba=[0.60, 0.54, 0.46, 1.0],
                contype=_WORLD_CONTYPE, conaffinity=_WORLD_CONAFF)
    leg_h = -TABLE_THICKNESS - FLOOR_Z
    for k, (x, y) in enumerate([(TABLE_X[0] + 0.05, TABLE_Y[0] + 0.05), (TABLE_X[0] + 0.05, TABLE_Y[1] - 0.05),
                                (TABLE_X[1] - 0.05, TABLE_Y[0] + 0.05), (TABLE_X[1] - 0.05, TABLE_Y[1] - 0.05)]):
        wb.add_geom(name=f"table/leg/{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.025, 0.025, leg_h / 2],
                    pos=[x, y, FLOOR_Z + leg_h / 2], rgba=[0.35, 0.33, 0.30, 1.0],
                    contype=_WORLD_CONTYPE, conaffinity=_WORLD_CONAFF)
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4.0, 4.0, 0.1], pos=[0.0, 0.0, FLOOR_Z],
                rgba=[0.45, 0.47, 0.50, 1.0], contype=_WORLD_CONTYPE, conaffinity=_WORLD_CONAFF)
    wb.add_light(name="key", pos=[0.5, -0.5, 2.0], dir=[-0.1, 0.3, -1.0], diffuse=[0.45, 0.45, 0.45],
                 specular=[0.1, 0.1, 0.1], castshadow=False, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    wb.add_light(name="fill", pos=[1.5, 0.8, 1.5], dir=[-1.0, -0.5, -1.0], diffuse=[0.20, 0.20, 0.20],
                 specular=[0.0, 0.0, 0.0], castshadow=False, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)

    # --- scene objects: one free body per instance (a kinematic one, a person's hand, is a mocap
    # body the sim moves), geoms named <instance>/<part>/<k>
    for p in placed_objects:
        kinematic = p.spec.category != objlib.ITEM_LABEL and objlib.type_info(p.type).kinematic
        body = wb.add_body(name=p.id, pos=list(p.body_position()), quat=_yaw_quat(p.yaw), mocap=kinematic)
        if not kinematic:
            body.add_freejoint(name=f"{p.id}/free")
        contact = ITEM_CONTACT if p.spec.category == objlib.ITEM_LABEL else OBJECT_CONTACT
        counters: dict[str, int] = {}
        for g in p.spec.geoms:
            k = counters.get(g.part, 0)
            counters[g.part] = k + 1
            friction, priority = list(contact["friction"]), contact.get("priority", 0)
            if g.friction is not None:  # its own friction governs its contacts
                friction[0], priority = g.friction, max(priority, 1)
            body.add_geom(name=objlib.geom_name(p.id, g.part, k), type=_GEOM_TYPES[g.type],
                          size=_mj_size(g), pos=list(g.pos), quat=list(g.quat), rgba=list(g.rgba),
                          mass=float(g.mass), condim=contact["condim"], friction=friction,
                          priority=priority,
                          solref=list(contact.get("solref", (0.02, 1.0))),
                          contype=_WORLD_CONTYPE, conaffinity=_WORLD_CONAFF)

    try:
        model = spec.compile()
    except Exception as e:
        raise ValueError(f"MuJoCo could not compile the cell model: {e}") from e
    return _index(model, spec, urdf, cfg, placed_objects)


_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
}


def _mj_size(g: objlib.GeomSpec) -> list[float]:
    s = list(g.size) + [0.0] * (3 - len(g.size))
    return [float(v) for v in s[:3]]


def _index(model, spec, urdf, cfg, placed_objects) -> BuiltModel:
    def jid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    def aid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)

    def bid(name):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    arm_j = [jid(j) for j in ARM_JOINTS]
    link_bodies = {name: bid(name) for name in urdf.links if bid(name) >= 0}
    missing = [name for name in urdf.links if name not in link_bodies]
    if missing:
        raise UrdfError(f"URDF {urdf.path}: links {missing} did not become MuJoCo bodies")
    finger_geoms = {ln: {g for g in range(model.ngeom) if model.geom_bodyid[g] == link_bodies[ln]}
                    for ln in FINGER_LINKS}
    bm = BuiltModel(
        model=model, spec=spec, urdf=urdf, config=cfg,
        arm_qadr=np.array([model.jnt_qposadr[j] for j in arm_j]),
        arm_dofadr=np.array([model.jnt_dofadr[j] for j in arm_j]),
        arm_pos_act=np.array([aid(f"{j}/position") for j in ARM_JOINTS]),
        arm_vel_act=np.array([aid(f"{j}/velocity") for j in ARM_JOINTS]),
        finger_qadr=int(model.jnt_qposadr[jid(FINGER_JOINT)]),
        mimic_qadr=int(model.jnt_qposadr[jid(MIMIC_JOINT)]),
        finger_dofadr=int(model.jnt_dofadr[jid(FINGER_JOINT)]),
        mimic_dofadr=int(model.jnt_dofadr[jid(MIMIC_JOINT)]),
        gripper_act=aid("gripper"),
        tcp_body=bid(TCP_LINK),
        camera_id=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME),
        camera_body=bid(CAMERA_LINK),
        link_bodies=link_bodies,
        finger_geoms=finger_geoms,
    )
    for p in placed_objects:
        b = bid(p.id)
        bm.object_bodies[p.id] = b
        if model.body_mocapid[b] >= 0:
            bm.object_mocap[p.id] = int(model.body_mocapid[b])
        else:
            bm.object_qadr[p.id] = int(model.jnt_qposadr[jid(f"{p.id}/free")])
        bm.object_types[p.id] = p.type
        bm.object_specs[p.id] = p.spec
        for g in range(model.ngeom):
            if model.geom_bodyid[g] == b:
                parsed = objlib.parse_geom_name(bm.geom_name(g))
                if parsed:
                    bm.geom_part[g] = (parsed[0], parsed[1])
    return bm


def set_joint_state(bm: BuiltModel, data: mujoco.MjData, arm_q, finger_q: float) -> None:
    """Put the arm and the fingers (mimic applied) at a configuration, at rest."""
    data.qpos[bm.arm_qadr] = np.asarray(arm_q, dtype=float)
    data.qpos[bm.finger_qadr] = finger_q
    data.qpos[bm.mimic_qadr] = finger_q
    data.qvel[bm.arm_dofadr] = 0.0
    data.qvel[bm.finger_dofadr] = 0.0
    data.qvel[bm.mimic_dofadr] = 0.0
