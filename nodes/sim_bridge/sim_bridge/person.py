"""The person of a handover scene: their hand (a kinematic `hand` object) waits palm up; once a
tool the gripper holds has stayed still with its handle over the hand for `wait_s`, the hand rises
toward the handle until it presses on it, and stays there. Part of the world, so it reads the
sim's ground truth; the cell only sees the hand through the camera and feels the touch in the
arm's joint efforts."""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from . import outcome
from .model_builder import BuiltModel


@dataclass
class PersonConfig:
    reach_m: float = 0.10  # horizontal distance of the handle's centre from the hand to reach for it
    still_m_s: float = 0.01  # the handle counts as still below this speed
    wait_s: float = 3.0  # how long the handle must be still over the hand (the robot offers it 2 s)
    speed_m_s: float = 0.03  # the hand's speed toward the handle
    press_n: float = 3.0  # the hand stops rising once it presses on the handle with this force
    max_raise_m: float = 0.20  # and gives up this far above where it started


class Person:
    WAITING, REACHING, HOLDING = "waiting", "reaching", "holding"

    def __init__(self, bm: BuiltModel, hand: str, config: PersonConfig | None = None):
        self.cfg = config or PersonConfig()
        self.hand = hand
        self.mocap = bm.object_mocap[hand]
        self.state = self.WAITING
        self._still_since: float | None = None
        self._last: tuple[float, np.ndarray] | None = None
        self._z0: float | None = None

    def update(self, bm: BuiltModel, data: mujoco.MjData) -> None:
        """Advances the person to the data's time (call every few physics steps)."""
        cfg, t = self.cfg, float(data.time)
        if self._z0 is None:
            self._z0 = float(data.mocap_pos[self.mocap][2])
        if self.state == self.WAITING:
            tool = outcome.held_object(bm, data)
            handle = outcome.part_centre(bm, data, tool, "grasp") if tool else None
            if handle is None or bm.object_specs[tool].category != "tool":
                self._still_since, self._last = None, None
                return
            hand = data.mocap_pos[self.mocap]
            speed = np.inf
            if self._last is not None and t > self._last[0]:
                speed = float(np.linalg.norm(handle - self._last[1]) / (t - self._last[0]))
            self._last = (t, handle.copy())
            if np.linalg.norm((handle - hand)[:2]) > cfg.reach_m or speed > cfg.still_m_s:
                self._still_since = None
                return
            self._still_since = t if self._still_since is None else self._still_since
            if t - self._still_since >= cfg.wait_s:
                self.state = self.REACHING
                self._tool = tool
            return
        if self.state == self.REACHING:
            dt = t - self._last[0]
            self._last = (t, self._last[1])
            pressed = outcome.touch_force(bm, data, self.hand, self._tool, "grasp") >= cfg.press_n
            if pressed or data.mocap_pos[self.mocap][2] - self._z0 >= cfg.max_raise_m:
                self.state = self.HOLDING
                return
            data.mocap_pos[self.mocap][2] += cfg.speed_m_s * dt
