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
import subprocess
import time
from pathlib import Path

import pytest
from cell_harness import ProcessOutput, RosClient

REPO = Path(__file__).resolve().parents[2]
SCENE = REPO / "tests" / "data" / "scenes" / "pick_block"
# knife_cake_clutter through the rgbd sensor model (tests/bags/make_scene_bag.sh, AFFGRASP_CAMERA_MODEL=rgbd)
RGBD_SCENE = REPO / "tests" / "data" / "scenes" / "knife_cake_clutter_rgbd"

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


class BagProc(ProcessOutput):
    """`affgrasp_bag ...` running in the background, its output collected."""

    def __init__(self, *args: str, domain: int):
        super().__init__([bag_binary(), *args], env_for(domain))

    def wait_for(self, predicate, timeout: float, what: str):
        self.wait_until(predicate, timeout, lambda: f"timed out waiting for {what}; output:\n{self.output()}")


def run_bag(*args: str, domain: int | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(bag_binary()), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env_for(domain if domain is not None else 0))


def info_json(bag: Path, verify: bool = True) -> dict:
    args = ["info", str(bag), "--json"] + (["--verify"] if verify else [])
    r = run_bag(*args)
    assert r.returncode in (0, 2), r.stderr
    return json.loads(r.stdout)


class RosNode(RosClient):
    """A real rclpy node on one domain, in its own context, that can keep raw messages."""

    def __init__(self, domain: int, name: str = "bag_test"):
        super().__init__(domain, name)
        self.received: dict[str, list[tuple[float, bytes]]] = {}

    def subscribe_raw(self, topic: str, msg_cls, qos):
        """Keeps every serialized message that arrives on `topic`, with its arrival time."""
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(msg_cls, topic, lambda raw: box.append((time.monotonic(), bytes(raw))),
                                      qos, raw=True)

    def waited_detail(self) -> str:
        return "; received " + str({k: len(v) for k, v in self.received.items()})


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
            p.wait_exit(10)
        except subprocess.TimeoutExpired:
            p.kill()
