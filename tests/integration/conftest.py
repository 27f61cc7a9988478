"""Shared harness of the headless integration tests: run a launch file with the real launcher,
and talk to the running graph from a real rclpy node.

Every test runs inside the private network namespace that scripts/test.sh makes (DDS stays on
loopback), each launch on its own ROS domain, so that tests never see each other's traffic.
"""
from __future__ import annotations

import itertools
import json
import os
import re
from pathlib import Path

import pytest
import yaml
from cell_harness import ProcessOutput, RosClient, readers_matched

REPO = Path(__file__).resolve().parents[2]
LAUNCH_DIR = REPO / "launch_configs"

# Large images from RustDDS need bigger Fast DDS socket buffers on the rclpy side (docs/conventions.md).
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4MB")

_domains = itertools.count((os.getpid() % 50) * 4 + 1)


def pytest_configure(config):
    if os.environ.get("AFFGRASP_NETNS") != "1":
        pytest.exit("the integration tests speak DDS: run them through scripts/test.sh "
                    "(inside a private network namespace with only loopback)", returncode=2)
    for var in ("AFFGRASP_BIN_DIR", "AFFGRASP_PYTHON"):
        if not os.environ.get(var):
            pytest.exit(f"{var} is not set: run the tests through scripts/test.sh", returncode=2)


def launch_default(launch_file: str, argument: str) -> str:
    """What a launch argument is when a test does not set it: its default in the launch file, a
    `$(env VAR fallback)` read from this environment as the launcher does."""
    doc = yaml.safe_load((LAUNCH_DIR / launch_file).read_text())
    value = str(doc["arguments"][argument]["default"])
    m = re.fullmatch(r"\$\(env (\w+) (\S+)\)", value)
    return os.environ.get(m[1], m[2]) if m else value


def next_domain() -> int:
    return next(_domains) % 200 + 1


class Launch(ProcessOutput):
    """The launcher running one launch file, its output collected line by line."""

    def __init__(self, launch_file, *arguments: str, domain: int | None = None, extra_env=None):
        self.domain = domain if domain is not None else next_domain()
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain))
        env.update(extra_env or {})
        super().__init__([Path(os.environ["AFFGRASP_BIN_DIR"]) / "affgrasp_launch", launch_file, *arguments], env)

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        """Waits until a line matches; fails with the output's last lines otherwise."""
        rx = re.compile(pattern)
        seen = 0

        def first_match(lines):  # called with the lines locked: each line is searched once
            nonlocal seen
            m = next((m for m in map(rx.search, lines[seen:]) if m), None)
            seen = len(lines)
            return m

        return self.wait_until(first_match, timeout, lambda: f"no line matching {pattern!r} within {timeout} s; "
                               "output:\n" + "\n".join(self.lines[-80:]))

    def wait_up(self, timeout: float = 90.0):
        self.wait_for(r"\[launch\] all \d+ nodes up", timeout)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Keeps each phase's report on the test item, so that fixtures can see whether it failed."""
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


@pytest.fixture
def launch(request):
    """Starts launch files; stops them after the test. A failed test prints the tail of each
    launch's output (every node's log) with its report."""
    started: list[Launch] = []

    def start(launch_file, *arguments, **kw) -> Launch:
        lf = Path(launch_file)
        if not lf.is_absolute():
            lf = LAUNCH_DIR / lf
        l = Launch(lf, *arguments, **kw)
        started.append(l)
        return l

    yield start
    for l in started:
        l.stop()
    rep = getattr(request.node, "rep_call", None)
    if rep is not None and rep.failed:
        for l in started:
            print(f"--- last 200 lines of the launch on domain {l.domain}:")
            print("\n".join(l.lines[-200:]))


class Client(RosClient):
    """A real rclpy node on the launch's domain, with helpers to wait on the graph."""

    def __init__(self, domain: int, name: str = "test_client"):
        super().__init__(domain, name)

    def wait_matched(self, pub, *nodes: str, timeout: float = 30.0):
        """Waits until `pub` may publish a one-shot message: see `cell_harness.readers_matched`
        (`nodes` default: the executor)."""
        nodes = nodes or ("primitive_executor",)
        self.spin_until(lambda: readers_matched(self.node, pub, nodes), timeout,
                        f"the readers of {pub.topic_name} ({', '.join(nodes)}) to match")

    def call(self, srv_type, name: str, request=None, timeout: float = 20.0):
        cli = self.node.create_client(srv_type, name)
        self.spin_until(lambda: cli.service_is_ready(), timeout, f"service {name}")
        fut = cli.call_async(request if request is not None else srv_type.Request())
        self.spin_until(lambda: fut.done(), timeout, f"a response from {name}")
        self.node.destroy_client(cli)
        return fut.result()

    def trial_outcome(self) -> dict:
        from std_srvs.srv import Trigger

        r = self.call(Trigger, "/sim_bridge/trial_outcome")
        assert r.success, r.message
        return json.loads(r.message)



@pytest.fixture
def client_for():
    made: list[Client] = []

    def make(launch: Launch) -> Client:
        c = Client(launch.domain)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()
