"""What the pytest suites that drive real processes share (tests/integration, tests/bags): a
child process whose output is collected line by line, a real rclpy node in a context of its
own, and when a one-shot message can be published. `pytest.ini` puts this folder on the import
path (the benchmark drivers in tests/bench put it there themselves)."""
from __future__ import annotations

import os
import signal
import subprocess
import threading
import time


def serves(writer, reader) -> bool:
    """Whether a writer of QoS `writer` can match a reader of QoS `reader` (DDS request/offered:
    durability and reliability)."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    if writer.durability == DurabilityPolicy.VOLATILE and reader.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        return False
    return not (writer.reliability == ReliabilityPolicy.BEST_EFFORT and reader.reliability == ReliabilityPolicy.RELIABLE)


def readers_matched(node, pub, nodes=("primitive_executor",)) -> bool:
    """Whether `pub` has matched the readers of `nodes` and every other reader of its topic the
    graph of `node` shows that its QoS can serve. A count above zero is not enough: a topic may
    have several such readers (the executor reads `/affgrasp/task` twice, volatile and transient
    local), and a volatile writer never sends a sample to a reader it matched after the write.
    Under packet loss one match can come seconds before the other, and a message published in
    between never reached the reader matched late."""
    readers = [e for e in node.get_subscriptions_info_by_topic(pub.topic_name) if serves(pub.qos_profile, e.qos_profile)]
    named = {e.node_name for e in readers}
    return all(n in named for n in nodes) and pub.get_subscription_count() >= len(readers)


class ProcessOutput:
    """A child process (its own session, so its whole group can be killed), stdout and stderr
    collected line by line by a reader thread."""

    def __init__(self, cmd: list[str], env: dict):
        self.args = [str(a) for a in cmd]
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=env, start_new_session=True)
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

    def wait_until(self, predicate, timeout: float, failure):
        """Waits until `predicate(lines)` gives a value and returns it; raises AssertionError with
        `failure()` when the time is up or the process has ended with all its output read."""
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                value = predicate(self.lines)
                if value:
                    return value
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    raise AssertionError(failure())
                self._cv.wait(min(left, 0.2))

    def wait_exit(self, timeout: float) -> int:
        rc = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=5)
        return rc

    def signal(self, sig=signal.SIGINT):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=5)

    def stop(self, timeout: float = 20):
        """SIGINT, then SIGKILL to the group if it has not ended after `timeout` s."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.kill()
        self._reader.join(timeout=5)


class RosClient:
    """A real rclpy node on one domain, in a context of its own."""

    def __init__(self, domain: int, name: str):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate, timeout: float, what: str = "a condition"):
        """Spins until `predicate()` gives a value and returns it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)
            value = predicate()
            if value:
                return value
        raise AssertionError(f"timed out after {timeout} s waiting for {what}{self.waited_detail()}")

    def waited_detail(self) -> str:
        """What a timed-out wait adds to its message (nothing here)."""
        return ""

    def spin_for(self, seconds: float):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)
