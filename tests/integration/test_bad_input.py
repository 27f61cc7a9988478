"""Bad input gets a clear error and no motion: a launch file with a typo, a URDF that does not
parse, a scene naming an unknown object, unreachable and malformed grasp goals, a goal while
another runs, and a required node killed mid-run."""
from __future__ import annotations

import os
import re
import signal
import subprocess
from pathlib import Path

from geometry_msgs.msg import PoseStamped
from trajectory_msgs.msg import JointTrajectory

from conftest import LAUNCH_DIR, REPO
from test_pick import StatusLog, send_goal, top_down_grasp, wait_for_robot


def launcher(*args, timeout=60, env=None):
    cmd = [str(Path(os.environ["AFFGRASP_BIN_DIR"]) / "affgrasp_launch"), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)


def test_a_launch_file_with_a_typo_names_line_and_column_and_starts_nothing(tmp_path):
    text = (LAUNCH_DIR / "cell_sim.yaml").read_text().replace("    parameters:", "    paramters:", 1)
    bad = tmp_path / "cell_sim.yaml"
    bad.write_text(text)
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "paramters:" in l)
    r = launcher(bad)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "paramters" in out and f"line {line}" in out and "column" in out, out
    assert "started" not in out, out


def test_a_urdf_that_does_not_parse_stops_the_launch_with_its_error(tmp_path, launch):
    broken = tmp_path / "broken.urdf"
    broken.write_text((REPO / "urdf/affgrasp_arm.urdf").read_text()[:2000])  # cut mid-element
    l = launch("cell_sim.yaml", f"urdf:={broken}")
    rc = l.wait_exit(90)
    out = l.output()
    assert rc == 3, out
    assert "required node" in out and str(broken) in out, out


def test_a_scene_with_an_unknown_object_stops_the_sim_bridge_naming_it(tmp_path, launch):
    scene = tmp_path / "bad_scene.yaml"
    scene.write_text("objects:\n  - {id: thing_1, type: teapot, xyz: [0.45, 0.0, 0.0], yaw: 0.0}\n")
    l = launch("cell_sim.yaml", f"scene:={scene}")
    rc = l.wait_exit(90)
    out = l.output()
    assert rc == 3, out
    assert "required node sim_bridge exited" in out and "teapot" in out, out


def _arm_commands(client):
    sent: list[JointTrajectory] = []
    client.node.create_subscription(JointTrajectory, "/arm_controller/joint_trajectory", sent.append, 50)
    return sent


def _joints(states):
    return list(states[-1].position)


def test_unreachable_and_malformed_goals_are_refused_without_motion(launch, client_for):
    l = launch("cell_sim.yaml")
    l.wait_up()
    c = client_for(l)
    states = wait_for_robot(c)
    status = StatusLog(c)
    commands = _arm_commands(c)
    before = _joints(states)

    far = top_down_grasp(1.5, 0.0, 0.05, 0.0)  # 1.5 m away: beyond the arm's reach
    below = top_down_grasp(0.45, 0.0, -0.02, 0.0)  # under the table top: outside the workspace
    nan = top_down_grasp(float("nan"), 0.0, 0.1, 0.0)
    zero_q = top_down_grasp(0.45, 0.0, 0.1, 0.0)
    zero_q.pose.orientation.x = zero_q.pose.orientation.y = zero_q.pose.orientation.z = 0.0
    zero_q.pose.orientation.w = 0.0
    unknown_frame = top_down_grasp(0.45, 0.0, 0.1, 0.0)
    unknown_frame.header.frame_id = "map"
    cases = {"far": (far, "inverse kinematics"), "below": (below, "workspace"), "nan": (nan, "non-finite"),
             "zero quaternion": (zero_q, "non-finite"), "unknown frame": (unknown_frame, "`map`")}
    pub = send_goal(c, PoseStamped())  # matched; an all-zero pose is itself unreachable
    c.spin_until(lambda: status.failure(), 30, "the refusal of an all-zero pose")
    for name, (goal, reason) in cases.items():
        n = len(status.items)
        pub.publish(goal)
        refusal = c.spin_until(
            lambda: next((s for s in status.items[n:] if StatusLog.value(s, "state") == "refused"), None),
            30, f"the refusal of the {name} goal")
        assert reason in refusal.message, (name, refusal.message)
    c.spin_for(1.0)
    assert commands == [], f"{len(commands)} trajectories were sent for refused goals"
    after = _joints(states)
    assert max(abs(a - b) for a, b in zip(before, after)) < 1e-3, (before, after)


def test_a_goal_while_another_runs_is_refused_and_the_first_completes(launch, client_for):
    l = launch("cell_sim.yaml")
    l.wait_up()
    c = client_for(l)
    wait_for_robot(c)
    status = StatusLog(c)
    block = c.trial_outcome()["objects"]["block_1"]["position"]
    pub = send_goal(c, top_down_grasp(*block, 0.0))
    c.spin_until(lambda: status.find("approach", "running"), 60, "the first pick to be under way")
    pub.publish(top_down_grasp(0.40, 0.1, 0.05, 0.0))
    busy = c.spin_until(lambda: status.find("accept", "refused"), 30, "the second goal's refusal")
    assert "busy" in busy.message
    c.spin_until(lambda: status.find("all stages", "done") or any(
        StatusLog.value(s, "state") == "failed" for s in status.items), 90, "the first pick")
    assert status.find("all stages", "done"), status.text()


def pick_the_block_until(launch, client_for, launch_file, stage: str):
    """Launches `launch_file`, sends a top-down pick of the scene's block and waits until `stage`
    runs; returns the launch, the client, the status log and the sim bridge's pid."""
    l = launch(launch_file)
    l.wait_up()
    c = client_for(l)
    wait_for_robot(c)
    status = StatusLog(c)
    block = c.trial_outcome()["objects"]["block_1"]["position"]
    send_goal(c, top_down_grasp(*block, 0.0))
    c.spin_until(lambda: status.find(stage, "running"), 60, f"{stage} to start")
    pid = int(l.wait_for(r"started sim_bridge \(pid (\d+)\)", 5).group(1))
    return l, c, status, pid


def test_killing_the_sim_mid_pick_stops_the_launch_non_zero(launch, client_for):
    l, c, status, pid = pick_the_block_until(launch, client_for, "cell_sim.yaml", "move to pre-grasp")
    os.kill(pid, signal.SIGKILL)
    rc = l.wait_exit(60)
    out = l.output()
    assert rc == 3, out
    assert "required node sim_bridge exited" in out, out


def test_the_executor_stops_when_joint_states_go_silent(tmp_path, launch, client_for):
    # The sim bridge not required here, so that the launch keeps the executor running after the
    # sim dies and the executor's own reaction shows.
    text = (LAUNCH_DIR / "cell_sim.yaml").read_text().replace(
        "python_module: sim_bridge", "python_module: sim_bridge\n    required: false", 1)
    text = text.replace("$(dirname)", str(LAUNCH_DIR))
    lf = tmp_path / "cell_sim_optional.yaml"
    lf.write_text(text)
    l, c, status, pid = pick_the_block_until(launch, client_for, lf, "approach")
    os.kill(pid, signal.SIGKILL)
    failed = c.spin_until(lambda: status.failure(), 30, "the executor to notice")
    # on sim time, the simulator gone stops /clock too: the executor tells that from a stall
    assert "simulator lost: /clock and /joint_states silent" in failed.message, failed.message
    assert StatusLog.value(failed, "stage") == "approach", failed.message


def test_a_stalled_simulator_pauses_the_motion_and_does_not_fail_it(launch, client_for):
    """On sim time the executor measures silence on /clock: a simulator stopped for 4 s (longer than
    the 1 s joint_states_timeout_s, shorter than the 10 s clock_timeout_s) stops the clock with the
    arm, and the pick goes on once it runs again."""
    l, c, status, pid = pick_the_block_until(launch, client_for, "cell_sim.yaml", "approach")
    os.kill(pid, signal.SIGSTOP)
    try:
        c.spin_for(4.0)
    finally:
        os.kill(pid, signal.SIGCONT)
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 90, "the pick to finish")
    assert status.failure() is None, status.failure().message
    # the sim bridge says how far behind the wall clock the stop left its physics (whether the
    # stop landed inside an iteration, which it then also logs as stalled, or in a sleep between)
    lags = [float(m) for m in re.findall(r"physics ([0-9.]+) s behind the wall clock", l.output())]
    assert lags and max(lags) >= 3.5, l.output()[-3000:]
