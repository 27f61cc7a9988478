"""Collateral, judged by the sim's ground truth: while the cell does a task, no object other than
the tool and its target moves more than 2 cm or tips over (its up axis more than 20 degrees
from where it started), and in the tall-distractor scene nothing of the arm or the tool touches
the distractor at all."""
from __future__ import annotations

import os

import pytest

from conftest import LAUNCH_DIR
from judge import collateral
from test_tool_use import start_task

SEEDS = [int(s) for s in os.environ.get("AFFGRASP_COLLATERAL_SEEDS", "0,1").split(",") if s]


@pytest.mark.parametrize("scene", ["knife_cake.yaml", "knife_cake_clutter.yaml"])
@pytest.mark.parametrize("seed", SEEDS)
def test_cut_cake_leaves_every_other_object_where_it_stood(launch, client_for, scene, seed):
    c, status, l = start_task(launch, client_for, LAUNCH_DIR / "scenes" / scene, "cut cake", f"seed:={seed}")
    before = c.trial_outcome()
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 300, "the task to end")
    after = c.trial_outcome()
    assert status.failure() is None, status.text()
    tool = after["holding"] or "knife_1"
    hit = collateral(before, after, {tool, "cake_1"})
    print(f"{scene} seed {seed}: collateral {hit or 'none'}")
    assert not hit, hit


def test_cut_cake_goes_around_a_tall_bottle_between_the_arm_and_the_knife(launch, client_for):
    """The sim records every pair of things that touched (`touched`): the bottle may touch the
    table, and nothing else."""
    c, status, l = start_task(launch, client_for, LAUNCH_DIR / "scenes" / "knife_cake_tall.yaml", "cut cake")
    before = c.trial_outcome()
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 300, "the task to end")
    after = c.trial_outcome()
    assert status.failure() is None, status.text()
    assert after["holding"] == "knife_1", after["holding"]
    hit = collateral(before, after, {"knife_1", "cake_1"})
    assert not hit, hit
    bottle = [t for t in after["touched"] if "bottle_2" in t.split("|")]
    print(f"bottle_2 touched: {bottle}")
    assert bottle == ["bottle_2|world"], bottle
