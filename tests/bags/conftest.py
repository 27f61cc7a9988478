"""Harness of the bag interop tests: run `affgrasp_bag`, talk to it from real rclpy nodes, and
make and read bags with the independent `rosbags` package.

Every test runs inside a private network namespace with only loopback (scripts/netns.sh), each
on its own ROS domain. Run:
    scripts/netns.sh "$AFFGRASP_PYTHON" -m pytest -q tests/bags
"""
from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "tests" / "data" / "scenes" / "pick_block"

# Large images from RustDDS need bigger Fast DDS socket buffers on the rclpy side.
os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "DEFAULT?sockets_size=4MB")
os.environ.setdefault("ROS_DISTRO", "kilted")

_domains = itertools.count((os.getpid() % 40) * 5 + 20)


def pytest_configure(config):
    if os.environ.get("AFFGRASP_NETNS") != "1":
        pytest.exit("the bag tests speak DDS: run them inside scripts/netns.sh "
                    "(a private network namespace with only loopback)", returncode=2)


def next_domain() -> int:
    return next(_domains) % 200 + 21


def bag_binary() -> Path:
    bin_dir = Path(os.environ.get("AFFGRASP_BIN_DIR", REPO / "target" / "debug"))
    exe = bin_dir / "affgrasp_bag"
    if not exe.exists():
        pytest.exit(f"{exe} is missing: cargo build -p affgrasp_bag", returncode=2)
    return exe


def env_for(domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    venv = os.environ.get("AFFGRASP_VENV") or str(Path(os.sys.executable).resolve().parents[1])
    env.setdefault("AFFGRASP_VENV", venv)
    return env


class BagProc:
    """`affgrasp_bag ...` running in the background, its output collected."""

    def __init__(self, *args: str, domain: int):
        self.args = [str(bag_binary()), *map(str, args)]
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env=env_for(domain), start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.proc.stdout:
            with self._cv:
                self.lines.append(line.rstrip("\n"))
                self._cv.notify_all()
        with self._cv:
            self._cv.notify_all()

    def output(self) -> str:
        with self._cv:
            return "\n".join(self.lines)

    def wait_for(self, predicate, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        with self._cv:
            while not predicate(self.lines):
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None and not self._reader.is_alive():
                    raise AssertionError(f"timed out waiting for {what}; output:\n{self.output()}")
                self._cv.wait(min(left, 0.2))

    def signal(self, sig=signal.SIGINT):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def wait(self, timeout: float) -> int:
        rc = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5)
        return rc

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)


def run_bag(*args: str, domain: int | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(bag_binary()), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env_for(domain if domain is not None else 0))


def info_json(bag: Path, verify: bool = True) -> dict:
    args = ["info", str(bag), "--json"] + (["--verify"] if verify else [])
    r = run_bag(*args)
    assert r.returncode in (0, 2), r.stderr
    return json.loads(r.stdout)


class RosNode:
    """A real rclpy node on one domain, in its own context."""

    def __init__(self, domain: int, name: str = "bag_test"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, bytes]]] = {}

    def subscribe_raw(self, topic: str, msg_cls, qos):
        """Keeps every serialized message that arrives on `topic`, with its arrival time."""
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_cls, topic, lambda raw: box.append((time.monotonic(), bytes(raw))),
                                      qos, raw=True)

    def spin_until(self, predicate, timeout: float, what: str = "a condition"):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            if predicate():
                return
        raise AssertionError(f"timed out after {timeout} s waiting for {what}; received "
                             + str({k: len(v) for k, v in self.received.items()}))

    def spin_for(self, seconds: float):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture
def domain() -> int:
    return next_domain()


@pytest.fixture
def ros_node(domain):
    nodes: list[RosNode] = []

    def make(name: str = "bag_test") -> RosNode:
        n = RosNode(domain, name)
        nodes.append(n)
        return n

    yield make
    for n in nodes:
        n.close()


@pytest.fixture
def bag_proc(domain):
    procs: list[BagProc] = []

    def start(*args: str) -> BagProc:
        p = BagProc(*args, domain=domain)
        procs.append(p)
        return p

    yield start
    for p in procs:
        p.signal()
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
