"""The README's first command as its launch file runs it: `task_demo.yaml` ("cut cake" in
`knife_cake.yaml`; its pick_client publishes the task and ends the launch) exits 0 with every stage
done, and no node logs an ERROR line on the way."""
from __future__ import annotations

from test_tool_use import assert_no_error_lines


def test_the_demo_cuts_the_cake_and_exits_0_with_no_error_line(launch):
    l = launch("task_demo.yaml")
    rc = l.wait_exit(420)
    out = l.output()
    assert rc == 0, out[-6000:]
    assert "task: all stages: done" in out, out[-6000:]
    assert "task: applied: done: cut cake" in out, out[-6000:]
    assert_no_error_lines(l)
