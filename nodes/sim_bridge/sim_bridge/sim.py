"""The simulated cell without ROS: model + data + the two trajectory followers.

Everything the node publishes or serves is read from here, and everything it receives is handed
here; tests drive it directly.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from . import outcome
from .model_builder import ARM_JOINTS, FINGER_JOINT, BuiltModel, ModelConfig, build_model, set_joint_state
from .person import Person
from .scene import Scene
from .trajectory import (TABLE_TOP_Z, JointLimits, TrajectoryFollower, TrajectoryRequest, Workspace,
                         check_workspace, gripper_ctrl)

# Arm "home": tcp at (0.30, 0, 0.30) m in base_link pointing straight down, fingers open.
HOME_POSITIONS = (0.0, -0.073, 1.9905, 0.0, 1.2241, 0.0)
SETTLE_S = 0.25  # physics run after a scene load so objects rest before initial poses are taken
PERSON_EVERY = 10  # physics steps between updates of the scene's people
TOUCH_EVERY = 5  # physics steps between looks at the contacts, for the record of what touched what
SLIP_EVERY = 5  # physics steps between looks at what the gripper holds, for a scene's `slip`
SLIP_RELEASE_S = 0.5  # s not held that restart a `slip`'s count of time held


def _moving_link_bodies(bm: BuiltModel) -> dict[str, int]:
    """URDF links that an arm joint moves (the arm links, the gripper and fingers, the tcp)."""
    m = bm.model
    arm_bodies = {int(m.jnt_bodyid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in ARM_JOINTS}
    out = {}
    for name, b in bm.link_bodies.items():
        c = b
        while c > 0 and c not in arm_bodies:
            c = int(m.body_parentid[c])
        if c > 0:
            out[name] = b
    return out


def _forward(bm: BuiltModel, d: mujoco.MjData, links: dict[str, int], q) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    d.qpos[bm.arm_qadr] = q
    mujoco.mj_kinematics(bm.model, d)
    return d.xpos[bm.tcp_body].copy(), {n: d.xpos[b].copy() for n, b in links.items()}


@dataclass
class JointStateSample:
    names: list[str]
    position: list[float]
    velocity: list[float]
    effort: list[float]


class Simulator:
    def __init__(self, urdf_path: str, scene: Scene, config: ModelConfig | None = None,
                 home_positions=HOME_POSITIONS, finger_open: float | None = None,
                 workspace: Workspace | None = None):
        self.urdf_path = urdf_path
        self.config = config or ModelConfig()
        # the box arm trajectories keep the tcp in (the executor's defaults unless given)
        self.workspace = workspace or Workspace.from_bounds()
        self.home = np.asarray(home_positions, dtype=float)
        if self.home.shape != (len(ARM_JOINTS),):
            raise ValueError(f"home_positions must be {len(ARM_JOINTS)} numbers, got {list(home_positions)}")
        self.finger_open = finger_open
        self.bm: BuiltModel | None = None
        self.data: mujoco.MjData | None = None
        self.scene: Scene | None = None
        self.initial_positions: dict[str, np.ndarray] = {}
        self.initial_up: dict[str, np.ndarray] = {}  # each object's body z axis, after the settle
        self.load(scene, keep_time=False)

    # ------------------------------------------------------------------ scene
    def load(self, scene: Scene, keep_time: bool = True) -> None:
        """(Re)build the model for ``scene``; the arm returns home, sim time keeps running."""
        bm = build_model(self.urdf_path, scene.objects, self.config)
        arm_lim = JointLimits.from_urdf(bm.urdf, ARM_JOINTS)
        bad = np.nonzero((self.home < arm_lim.lower) | (self.home > arm_lim.upper))[0]
        if bad.size:
            raise ValueError(f"home_positions: {ARM_JOINTS[bad[0]]} = {self.home[bad[0]]} outside the URDF limits")
        fk_data = mujoco.MjData(bm.model)
        moving = _moving_link_bodies(bm)
        tcp0, links0 = _forward(bm, fk_data, moving, self.home)
        if self.workspace.outside(tcp0):
            raise ValueError(f"home_positions put the tool-centre point at {np.round(tcp0, 3).tolist()} m, outside "
                             f"the workspace {self.workspace.lower.tolist()}..{self.workspace.upper.tolist()}")
        low = [n for n, p in links0.items() if p[2] < TABLE_TOP_Z]
        if low:
            raise ValueError(f"home_positions put link {low[0]} below the table top")
        grip_lim = JointLimits.from_urdf(bm.urdf, [FINGER_JOINT])
        open_q = float(grip_lim.upper[0] if self.finger_open is None else self.finger_open)
        if not grip_lim.lower[0] <= open_q <= grip_lim.upper[0]:
            raise ValueError(f"finger opening {open_q} outside the URDF limits")
        # everything that can fail is above: from here on the old scene is replaced
        t = self.data.time if (keep_time and self.data is not None) else 0.0
        data = mujoco.MjData(bm.model)
        data.time = t
        set_joint_state(bm, data, self.home, open_q)
        arm = TrajectoryFollower(arm_lim, self.home.copy())
        arm.hold(self.home, t)
        grip = TrajectoryFollower(grip_lim, np.array([open_q]), clamp_effort=True)
        grip.hold([open_q], t)
        self.bm, self.data, self.scene, self.arm, self.gripper = bm, data, scene, arm, grip
        self._fk_data, self._moving_links = fk_data, moving
        self.people = [Person(bm, o) for o, t in bm.object_types.items() if t == "hand"]
        self._steps = 0
        self._owners = outcome.geom_owners(bm)
        self._geom_names = [bm.geom_name(g) for g in range(bm.model.ngeom)]
        self.touched: set[tuple[str, str]] = set()
        self.touched_geoms: set[tuple[str, str]] = set()
        self._disturb = scene.disturb
        self._slip = scene.slip
        # the scene's `slip`: sim time its object has been held, and since when it has not been
        self._held_for = 0.0
        self._unheld_since: float | None = None
        self._slip_looked_at: float | None = None
        self.events: list[str] = []  # what a scene's faults did, for the node's log
        mujoco.mj_forward(bm.model, data)
        self.step_for(SETTLE_S)
        self.initial_positions = {oid: data.xpos[b].copy() for oid, b in bm.object_bodies.items()}
        self.initial_up = {oid: data.xmat[b].reshape(3, 3)[:, 2].copy() for oid, b in bm.object_bodies.items()}
        self._initial_qpos = {oid: data.qpos[qa:qa + 7].copy() for oid, qa in bm.object_qadr.items()}

    # ------------------------------------------------------------------ physics
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        return float(self.bm.model.opt.timestep)

    def _apply_controls(self) -> None:
        bm, d, t = self.bm, self.data, self.data.time
        q, v = self.arm.setpoint(t)
        d.ctrl[bm.arm_pos_act] = q
        d.ctrl[bm.arm_vel_act] = v
        g, _ = self.gripper.setpoint(t)
        f = self.gripper.effort(t)
        force = self.config.finger_force if f is None else f
        bm.model.actuator_forcerange[bm.gripper_act] = (-force, force)
        d.ctrl[bm.gripper_act] = gripper_ctrl(float(g[0]), force, self.config.finger_kp)

    def step(self, n: int = 1) -> None:
        m, d = self.bm.model, self.data
        for _ in range(n):
            self._apply_controls()
            mujoco.mj_step(m, d)
            self._steps += 1
            if self._steps % TOUCH_EVERY == 0 and d.ncon:
                pairs, geoms = outcome.touching(self._owners, self._geom_names, d)
                self.touched |= pairs
                self.touched_geoms |= geoms
            if self.people and self._steps % PERSON_EVERY == 0:
                for p in self.people:
                    p.update(self.bm, d)
            if self._slip is not None and self._steps % SLIP_EVERY == 0:
                self._slip_when_due()

    def step_for(self, seconds: float) -> None:
        self.step(max(0, int(round(seconds / self.timestep))))

    # ------------------------------------------------------------------ commands
    def disturb_once(self) -> str | None:
        """The scene's `disturb`, done once (at the first arm trajectory): moves the object, at
        rest, by its offset. Returns what it did, or None."""
        if self._disturb is None:
            return None
        oid, by = self._disturb
        self._disturb = None
        m, d = self.bm.model, self.data
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{oid}/free")
        qa, da = self.bm.object_qadr[oid], m.jnt_dofadr[j]
        d.qpos[qa:qa + 3] += np.asarray(by)
        d.qvel[da:da + 6] = 0.0
        mujoco.mj_forward(m, d)
        return f"disturb: moved {oid} by {list(by)} m at the first arm trajectory"

    def _slip_when_due(self) -> None:
        """The scene's `slip`: once its object has been held (ground truth) for its time, takes it
        out of the fingers and lays it at rest where it lay at the start, moved by its offset."""
        oid, after, by = self._slip
        now, last = self.time, self._slip_looked_at
        self._slip_looked_at = now
        if outcome.held_object(self.bm, self.data) != oid:
            # contact lost for a moment (a strike's impact) is not a release
            self._unheld_since = now if self._unheld_since is None else self._unheld_since
            if now - self._unheld_since > SLIP_RELEASE_S:
                self._held_for = 0.0
            return
        self._unheld_since = None
        self._held_for += 0.0 if last is None else now - last
        if self._held_for < after:
            return
        self._slip = None
        self._place_at_start(oid, by)
        self.events.append(f"slip: took {oid} out of the gripper after {after:g} s held; "
                           f"laid it where it lay at the start, moved by {list(by)} m")

    def _place_at_start(self, oid: str, by) -> None:
        m, d = self.bm.model, self.data
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{oid}/free")
        qa, da = self.bm.object_qadr[oid], m.jnt_dofadr[j]
        d.qpos[qa:qa + 7] = self._initial_qpos[oid]
        d.qpos[qa:qa + 3] += np.asarray(by)
        d.qvel[da:da + 6] = 0.0
        mujoco.mj_forward(m, d)

    def take_events(self) -> list[str]:
        """What the scene's faults did since the last call."""
        events, self.events = self.events, []
        return events

    def command_arm(self, req: TrajectoryRequest) -> None:
        """Raises TrajectoryError when rejected: by the joint limits and speeds, or because the
        tcp would leave the workspace box or a moving link origin go below the table (MuJoCo
        forward kinematics along the setpoint's path, the fingers as they are now)."""
        self.arm.accept(req, self.time, check=self._check_workspace)

    def arm_forward(self, q) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The tcp position and every moving link origin, base_link (= world), for arm angles q."""
        self._fk_data.qpos[:] = self.data.qpos
        return _forward(self.bm, self._fk_data, self._moving_links, q)

    def _check_workspace(self, spline, labels) -> None:
        check_workspace(spline, self.arm_forward, self.workspace, labels)

    def command_gripper(self, req: TrajectoryRequest) -> None:
        self.gripper.accept(req, self.time)

    # ------------------------------------------------------------------ state
    def joint_state(self) -> JointStateSample:
        bm, d = self.bm, self.data
        qadr = list(bm.arm_qadr) + [bm.finger_qadr, bm.mimic_qadr]
        dadr = list(bm.arm_dofadr) + [bm.finger_dofadr, bm.mimic_dofadr]
        eff = [float(d.qfrc_actuator[a]) for a in bm.arm_dofadr]
        f_finger = float(d.qfrc_actuator[bm.finger_dofadr])
        # the mimic finger is driven through the same mechanism: report the same actuator force
        eff += [f_finger, f_finger]
        return JointStateSample(bm.joint_names, [float(d.qpos[a]) for a in qadr],
                                [float(d.qvel[a]) for a in dadr], eff)

    def holding(self) -> bool:
        return outcome.held_object(self.bm, self.data) is not None

    def outcome(self) -> dict:
        return outcome.trial_outcome(self.bm, self.data, self.initial_positions, initial_up=self.initial_up,
                                     touched=self.touched,
                                     touched_geoms=self.touched_geoms)

    def object_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Ground truth, for the judge and viewers only: each scene object's body pose in base_link,
        position and quaternion (w, x, y, z)."""
        return {oid: (self.data.xpos[b].copy(), self.data.xquat[b].copy())
                for oid, b in self.bm.object_bodies.items()}

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Optical frame pose in base_link (= world): position, quaternion (w, x, y, z)."""
        b = self.bm.camera_body
        return self.data.xpos[b].copy(), self.data.xquat[b].copy()

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        b = self.bm.tcp_body
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()
