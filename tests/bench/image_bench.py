"""The rclpy side of the image-transport benchmark (libs/affgrasp_cell/benches/image_transport).

Two modes, each one process, talking over DDS to the other side (rclpy or Rust):

  pub  publish a colour (rgb8) and a depth (32FC1) image per frame at --rate Hz for --duration s,
       with the wall-clock send time in header.stamp and the frame number in header.frame_id;
       starts only once both topics have a matched reader here AND the subscriber has written
       --ready-file (it has matched us: see shared/notes/dds.md, "the start-up race").
  sub  receive both topics, write --ready-file once both have a matched writer, stop when
       --stop-file appears (or after --timeout s).

Results go to --out as JSON. The QoS is the sim bridge's camera profile, imported from the
package (nodes/sim_bridge) so that the benchmark follows it if it changes.

Run only inside scripts/netns.sh (DDS stays on loopback); the bench binary does that.
"""
from __future__ import annotations

import argparse
import array
import json
import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

REPO = Path(__file__).resolve().parents[2]


def camera_qos() -> tuple[QoSProfile, str]:
    """The sim bridge's camera QoS, and where it came from."""
    sys.path.insert(0, str(REPO / "nodes" / "sim_bridge"))
    sys.path.insert(0, str(REPO / "libs" / "affgrasp_objects"))
    try:
        from sim_bridge.node import QOS_SENSOR  # noqa: PLC0415 (imports MuJoCo; fine here)
        return QOS_SENSOR, "sim_bridge.node.QOS_SENSOR"
    except Exception as e:  # the package needs mujoco; the profile itself does not
        print(f"[image_bench] cannot import sim_bridge.node ({e!r}); using the same profile "
              "written out here", file=sys.stderr)
        return (QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                           history=HistoryPolicy.KEEP_LAST), "local copy (BEST_EFFORT, KEEP_LAST 1)")


def vm_hwm_kib() -> int | None:
    """This process's peak resident memory (VmHWM), KiB."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def wall_stamp(msg: Image, t: float) -> None:
    sec = int(t)
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = int((t - sec) * 1e9)


def wait_matched(node, executor, check, what: str, timeout: float) -> float:
    t0 = time.time()
    while not check():
        if time.time() - t0 > timeout:
            raise SystemExit(f"[image_bench] {node.get_name()}: {what} not matched after {timeout:.0f} s")
        executor.spin_once(timeout_sec=0.02)
    return time.time() - t0


def run_pub(a, node, executor, qos) -> dict:
    p_rgb = node.create_publisher(Image, a.color_topic, qos)
    p_depth = node.create_publisher(Image, a.depth_topic, qos)
    w, h = a.width, a.height
    # Frame content: a fixed pattern; byte 0 carries the frame number (checked by the subscriber).
    rgb_bytes = bytes(range(256)) * (w * h * 3 // 256) + bytes(w * h * 3 % 256)
    depth_bytes = array.array("f", [1.25]) * (w * h)
    depth_bytes = depth_bytes.tobytes()
    match_s = wait_matched(node, executor, lambda: p_rgb.get_subscription_count() > 0
                           and p_depth.get_subscription_count() > 0, "subscriber", a.timeout)
    t0 = time.time()
    while not os.path.exists(a.ready_file):
        if time.time() - t0 > a.timeout:
            raise SystemExit(f"[image_bench] the subscriber never wrote {a.ready_file}")
        executor.spin_once(timeout_sec=0.02)
    time.sleep(a.settle)
    n = int(round(a.rate * a.duration))
    period = 1.0 / a.rate
    start = time.time()
    late = 0
    sent = 0
    for i in range(n):
        due = start + i * period
        now = time.time()
        if due > now:
            time.sleep(due - now)
        elif now - due > period:
            late += 1
        # Built per frame as the sim bridge does (array('B', bytes) copy), stamped just before publish.
        rgb = Image(height=h, width=w, encoding="rgb8", is_bigendian=0, step=3 * w)
        rgb.data = array.array("B", rgb_bytes)
        rgb.data[0] = i % 256
        depth = Image(height=h, width=w, encoding="32FC1", is_bigendian=0, step=4 * w)
        depth.data = array.array("B", depth_bytes)
        depth.data[0] = i % 256
        rgb.header.frame_id = str(i)
        depth.header.frame_id = str(i)
        wall_stamp(rgb, time.time())
        p_rgb.publish(rgb)
        wall_stamp(depth, time.time())
        p_depth.publish(depth)
        sent += 1
    end = time.time()
    time.sleep(0.5)  # let the last frames leave before the participant goes
    return {"role": "pub", "sent": sent, "start": start, "end": end, "match_s": match_s,
            "frames_late": late, "send_rate_hz": (sent - 1) / (end - start) if sent > 1 else 0.0}


def run_sub(a, node, executor, qos) -> dict:
    records = {"color": [], "depth": []}
    expect_len = {"color": a.width * a.height * 3, "depth": a.width * a.height * 4}

    def on(kind):
        def cb(msg: Image):
            now = time.time()
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            try:
                seq = int(msg.header.frame_id)
            except ValueError:
                seq = -1
            ok = len(msg.data) == expect_len[kind] and (seq < 0 or msg.data[0] == seq % 256)
            records[kind].append([seq, stamp, now, ok])
        return cb

    s_rgb = node.create_subscription(Image, a.color_topic, on("color"), qos)
    s_depth = node.create_subscription(Image, a.depth_topic, on("depth"), qos)
    match_s = wait_matched(node, executor, lambda: s_rgb.get_publisher_count() > 0
                           and s_depth.get_publisher_count() > 0, "publisher", a.timeout)
    Path(a.ready_file).write_text("ready\n")
    t0 = time.time()
    while not os.path.exists(a.stop_file) and time.time() - t0 < a.timeout + a.duration:
        executor.spin_once(timeout_sec=0.05)
    return {"role": "sub", "match_s": match_s, "records": records}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["pub", "sub"])
    ap.add_argument("--out", required=True)
    ap.add_argument("--ready-file", required=True)
    ap.add_argument("--stop-file", default="")
    ap.add_argument("--rate", type=float, default=15.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--color-topic", default="/bench/color/image_raw")
    ap.add_argument("--depth-topic", default="/bench/depth/image_raw")
    ap.add_argument("--timeout", type=float, default=30.0, help="s to wait for matching")
    ap.add_argument("--settle", type=float, default=0.2, help="s between matching and the first frame")
    a = ap.parse_args(argv)
    if os.environ.get("AFFGRASP_NETNS") != "1":
        print("[image_bench] speaks DDS: run it inside scripts/netns.sh", file=sys.stderr)
        return 2
    qos, qos_from = camera_qos()
    rclpy.init()
    node = rclpy.create_node(f"image_bench_{a.mode}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        result = (run_pub if a.mode == "pub" else run_sub)(a, node, executor, qos)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    result["qos"] = qos_from
    result["vm_hwm_kib"] = vm_hwm_kib()
    result["fastdds_builtin_transports"] = os.environ.get("FASTDDS_BUILTIN_TRANSPORTS", "")
    Path(a.out).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
