"""Task strings on /affgrasp/task from a real rclpy client: refusals with a reason and no motion,
a task published once at start-up is not lost, one task at a time."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from test_bad_input import _arm_commands
from test_pick import StatusLog, wait_for_robot

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def task_refusal(client, status, pub, text, timeout=30):
    n = len(status.items)
    pub.publish(String(data=text))
    return client.spin_until(
        lambda: next((s for s in status.items[n:] if StatusLog.value(s, "goal") == "task"
                      and StatusLog.value(s, "state") in ("refused", "failed")), None),
        timeout, f"a refusal of {text!r}")


class TaskSession:
    """A launch with a client that publishes tasks (volatile, as `ros2 topic pub`) and records the
    executor's statuses and every arm command."""

    def __init__(self, launch, client_for, launch_file: str, *arguments: str):
        self.launch = l = launch(launch_file, *arguments)
        l.wait_up()
        self.client = c = client_for(l)
        self.states = wait_for_robot(c)
        self.status = StatusLog(c)
        self.commands = _arm_commands(c)
        self.pub = c.node.create_publisher(String, "/affgrasp/task", 10)
        c.wait_matched(self.pub)

    def refusal(self, text: str, timeout: float = 30):
        return task_refusal(self.client, self.status, self.pub, text, timeout)


def test_a_task_published_once_at_start_up_is_not_lost(launch, client_for):
    l = launch("cell_sim.yaml")
    c = client_for(l)
    status = StatusLog(c)
    # Published at once, before the executor exists: transient local keeps it for the late reader.
    pub = c.node.create_publisher(String, "/affgrasp/task", LATCHED)
    pub.publish(String(data="juggle the cake"))
    l.wait_up()
    s = c.spin_until(lambda: next((s for s in status.items if StatusLog.value(s, "stage") == "parse"), None),
                     60, "the executor to answer the early task")
    assert StatusLog.value(s, "state") == "refused" and "unknown verb" in s.message, s.message
    # Delivered once, though the executor reads the topic with two readers.
    c.spin_for(1.0)
    assert sum(1 for s in status.items if StatusLog.value(s, "stage") == "parse") == 1, status.text()


def test_malformed_unknown_and_unsupported_tasks_are_refused_without_motion(launch, client_for):
    t = TaskSession(launch, client_for, "cell_sim.yaml")
    c, states, status, commands, pub = t.client, t.states, t.status, t.commands, t.pub
    cases = {
        "": "empty",
        "   ": "empty",
        "juggle the cake": "unknown verb",
        "cut": "needs a target",
        "cut and scoop the cake": "ambiguous",
        "cut <cake>; rm -rf /": "characters",
        "don't cut the cake": "negated",
        "cut\x07cake": "control character (U+0007)",
        "cut the cake " * 16: "characters long",
        "scoop the soup": "no `scoop` primitive",
        "spread the pancake": "`spread` is not planned yet",
        "hand me the lightsaber": "not a tool the cell knows",
    }
    for text, reason in cases.items():
        s = task_refusal(c, status, pub, text)
        assert reason in s.message, (text, s.message)
    c.spin_for(0.5)
    assert commands == [], "a refused task moved the arm"
    before, after = states[0].position, states[-1].position
    assert max(abs(a - b) for a, b in zip(before, after)) < 1e-3


def test_a_task_without_perception_fails_at_detect_without_motion(launch, client_for):
    # cell_sim has no detector: the task is parsed, then the detect stage fails with a reason.
    t = TaskSession(launch, client_for, "cell_sim.yaml")
    s = t.refusal("cut the cake", timeout=40)
    assert StatusLog.value(s, "stage") == "detect" and "no answer" in s.message, s.message
    assert t.commands == []


def test_words_outside_the_lexicon_are_read_by_the_sentence_encoder(launch, client_for):
    # The executor reads tasks with all-MiniLM-L6-v2 behind the exact parser (scripts/text_model.sh).
    # cell_sim has no perception: a task that is read goes on to detect and fails there.
    t = TaskSession(launch, client_for, "cell_sim.yaml")
    s = t.refusal("juggle the cake")
    assert StatusLog.value(s, "stage") == "parse", s.message
    assert "unknown verb \"juggle\"" in s.message and "did you mean" in s.message, s.message
    # a tool the library lacks is refused at parse, naming the nearest tools
    s = t.refusal("pound the nail with the sledgehammer")
    assert StatusLog.value(s, "stage") == "parse", s.message
    assert "\"sledgehammer\" is not a tool the cell knows" in s.message, s.message
    assert "did you mean \"hammer\"" in s.message, s.message
    assert t.commands == []
    # "thwack" is in no lexicon list; its embedding is nearest the pounding verbs
    n = len(t.status.items)
    t.pub.publish(String(data="thwack the nail"))
    s = t.client.spin_until(lambda: next((x for x in t.status.items[n:] if StatusLog.value(x, "stage") == "parse"), None),
                            30, "the parse of 'thwack the nail'")
    assert StatusLog.value(s, "state") == "done", s.message
    assert "parse: done: pound nail" in s.message and "\"thwack\" read as \"pound\"" in s.message, s.message
    assert t.commands == []
