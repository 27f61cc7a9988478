"""The person of a handover scene: the hand waits, reaches for a handle held still over it, stops
once it presses on it; the handover judge reads where the handle is and who touches it."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from sim_bridge import outcome
from sim_bridge import person as person_mod
from sim_bridge.person import Person
from sim_bridge.scene import load_scene
from sim_bridge.sim import Simulator

SCENE = Path(__file__).resolve().parents[3] / "launch_configs" / "scenes" / "hammer_handover.yaml"


def hammer_over_the_hand(sim: Simulator, height: float = 0.04):
    """Without gravity, the hammer floats with its underside `height` above the palm, the head
    pointing away from the hand (along +y, the hand reaching in from -y)."""
    bm, d = sim.bm, sim.data
    bm.model.opt.gravity[:] = 0.0
    hand = d.xpos[bm.object_bodies["hand_1"]]
    q = bm.object_qadr["hammer_1"]
    # hammer body x (handle at -x) along world +y: yaw 90 degrees
    palm_top = hand[2] - bm.object_specs["hand_1"].rest_height + 0.025
    d.qpos[q:q + 3] = [hand[0], hand[1] + 0.10, palm_top + height + bm.object_specs["hammer_1"].rest_height]
    d.qpos[q + 3:q + 7] = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    d.qvel[:] = 0.0
    # the handle's centre straight over the hand's
    mujoco.mj_forward(bm.model, d)
    d.qpos[q:q + 2] += (hand - outcome.part_centre(bm, d, "hammer_1", "grasp"))[:2]
    mujoco.mj_forward(bm.model, d)


def held_still(sim: Simulator, seconds: float):
    """Steps the sim, putting the hammer back where it was every 10 steps (a stiff arm)."""
    q, v = sim.bm.object_qadr["hammer_1"], sim.bm.model.jnt_dofadr[sim.bm.model.body_jntadr[sim.bm.object_bodies["hammer_1"]]]
    pose = sim.data.qpos[q:q + 7].copy()
    for _ in range(int(round(seconds / sim.timestep / 10))):
        sim.step(10)
        sim.data.qpos[q:q + 7] = pose
        sim.data.qvel[v:v + 6] = 0.0


@pytest.fixture
def sim(urdf_path):
    return Simulator(urdf_path, load_scene(SCENE))


def test_the_hand_is_kinematic_and_waits_while_nothing_is_offered(sim):
    b = sim.bm.object_bodies["hand_1"]
    p0 = sim.data.xpos[b].copy()
    sim.step_for(2.0)
    assert sim.people[0].state == Person.WAITING
    np.testing.assert_allclose(sim.data.xpos[b], p0, atol=1e-9)
    assert sim.outcome()["handover"] == {"hand_1": None}


def test_a_handle_held_still_over_the_hand_is_reached_for_after_the_wait(sim, monkeypatch):
    hammer_over_the_hand(sim)
    monkeypatch.setattr(person_mod.outcome, "held_object", lambda bm, data: "hammer_1")
    p = sim.people[0]
    z0 = sim.data.mocap_pos[p.mocap][2]
    held_still(sim, p.cfg.wait_s - 0.3)
    assert p.state == Person.WAITING and sim.data.mocap_pos[p.mocap][2] == z0
    held_still(sim, 0.5)
    assert p.state == Person.REACHING
    held_still(sim, 3.0)
    assert p.state == Person.HOLDING
    raised = sim.data.mocap_pos[p.mocap][2] - z0
    assert 0.035 < raised < 0.06, raised  # the 4 cm to the handle, and the press
    h = sim.outcome()["handover"]["hand_1"]
    assert h["tool"] == "hammer_1" and h["hand_on_handle_n"] > 0.0, h
    assert h["handle_to_hand_m"] < 0.08 and h["handle_angle_deg"] < 30.0, h


def test_a_handle_that_does_not_keep_still_is_not_reached_for(sim, monkeypatch):
    hammer_over_the_hand(sim)
    monkeypatch.setattr(person_mod.outcome, "held_object", lambda bm, data: "hammer_1")
    q = sim.bm.object_qadr["hammer_1"]
    p = sim.people[0]
    for _ in range(40):  # the hammer jumps 1 cm every 0.1 s
        sim.data.qpos[q] += 0.01 * (1 if _ % 2 else -1)
        sim.step_for(0.1)
    assert p.state == Person.WAITING
