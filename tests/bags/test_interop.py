"""affgrasp_bag against an independent rosbag2 implementation (the `rosbags` package) and real
rclpy nodes: a rosbags-written bag plays into subscribers byte for byte with its recorded QoS;
what the cell records reads back in rosbags byte for byte; `info` agrees with rosbags; a killed
recorder leaves a bag that still opens; the kept scene feeds the camera topics."""
from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from conftest import RGBD_SCENE, SCENE, info_json, run_bag  # noqa: E402
import scene_msgs  # noqa: E402


def rclpy_qos(reliable: bool, depth: int = 10, transient_local: bool = False):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE)


def msg_class(type_name: str):
    import importlib

    pkg, _msg, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def read_rosbags(path: Path) -> dict[str, list[bytes]]:
    from rosbags.rosbag2 import Reader

    out: dict[str, list[bytes]] = {}
    with Reader(path) as r:
        for c, _t, raw in r.messages():
            out.setdefault(c.topic, []).append(bytes(raw))
    return out


def unpad(raw: bytes, length: int) -> bytes:
    """A message as a Fast DDS subscriber takes it from a RustDDS writer: the bytes sent, then up
    to 3 zero bytes of RTPS padding (RustDDS does not announce its padding in the encapsulation
    options, so Fast DDS hands it over). Anything else is returned unchanged, to fail the test."""
    tail = raw[length:]
    if len(tail) < 4 and tail == b"\0" * len(tail) and (len(raw) - 4) % 4 == 0:
        return raw[:length]
    return raw


@pytest.fixture(scope="module")
def rosbags_scene(tmp_path_factory) -> tuple[Path, list]:
    """A camera scene written by rosbags' own writer (MCAP, version 9)."""
    path = tmp_path_factory.mktemp("rosbags") / "scene"
    msgs = scene_msgs.scene_messages(frames=10, hz=10.0)
    scene_msgs.write_rosbags_bag(path, msgs, scene_msgs.TOPIC_QOS)
    return path, msgs


def assert_info_agrees_with_rosbags(path: Path):
    from rosbags.rosbag2 import Reader

    ours = info_json(path, verify=True)
    assert ours["problems"] == [], ours["problems"]
    with Reader(path) as r:
        theirs = {c.topic: (c.msgtype, c.msgcount) for c in r.connections}
        assert ours["message_count"] == r.message_count
        # rosbags reports the span of log times plus one nanosecond (its end is exclusive).
        assert ours["duration_ns"] + 1 == r.duration
        assert ours["start_ns"] == r.start_time
    assert {t["name"]: (t["type_name"], t["count"]) for t in ours["topics"]} == theirs


def test_a_rosbags_bag_plays_into_subscribers_byte_for_byte_with_its_qos(rosbags_scene, ros_node, bag_proc):
    path, msgs = rosbags_scene
    want: dict[str, list[bytes]] = {}
    for topic, _ty, _ns, data in msgs:
        want.setdefault(topic, []).append(data)
    n = ros_node("scene_listener")
    types = dict(scene_msgs.CAMERA_TOPICS, **{"/joint_states": "sensor_msgs/msg/JointState",
                                               "/clock": "rosgraph_msgs/msg/Clock"})
    for topic, ty in types.items():
        reliable = topic in ("/joint_states", "/clock")
        n.subscribe_raw(topic, msg_class(ty), rclpy_qos(reliable, depth=100))
    p = bag_proc("play", path, "--delay", "2.5")
    n.spin_until(lambda: all(len(n.received.get(t, [])) >= len(want[t]) for t in want), 40,
                 "every message of the bag")
    # Sensor data stays sensor data: the player offers what was recorded.
    from rclpy.qos import ReliabilityPolicy

    for topic in types:
        infos = n.node.get_publishers_info_by_topic(topic)
        assert infos, f"no publisher of {topic}"
        expect = ReliabilityPolicy.RELIABLE if topic in ("/joint_states", "/clock") else ReliabilityPolicy.BEST_EFFORT
        assert {i.qos_profile.reliability for i in infos} == {expect}, topic
    assert p.wait_exit(20) == 0, p.output()
    for topic, data in want.items():
        got = [unpad(raw, len(orig)) for (_t, raw), orig in zip(n.received[topic], data)]
        assert got == data, f"{topic}: {len(got)} received, {len(data)} in the bag, not byte-identical"


def test_what_the_cell_records_reads_back_in_rosbags_byte_for_byte(tmp_path, ros_node, bag_proc):
    from rosbags.rosbag2 import Reader

    out = tmp_path / "recorded"
    small = [scene_msgs.image(i, 1000 + i, depth=i % 2 == 1, width=64, height=48) for i in range(6)]
    big = [scene_msgs.image(i, 2000 + i, depth=False) for i in range(3)]
    strings = [scene_msgs.string("x" * k) for k in range(9)]  # every length mod 4
    joints = [scene_msgs.joint_state(i, 3000 + i) for i in range(10)]
    topics = {
        "/chatter": ("std_msgs/msg/String", strings, True),
        "/joint_states": ("sensor_msgs/msg/JointState", joints, True),
        "/camera/color/image_raw": ("sensor_msgs/msg/Image", big, False),
        "/camera/small/image_raw": ("sensor_msgs/msg/Image", small, False),
    }
    rec = bag_proc("record", "-o", out, *topics.keys())
    n = ros_node("publisher")
    pubs = {t: n.node.create_publisher(msg_class(ty), t, rclpy_qos(rel, depth=20))
            for t, (ty, _m, rel) in topics.items()}
    rec.wait_for(lambda lines: sum("recording" in l and "topic=" in l for l in lines) >= len(topics), 20,
                 "the recorder to subscribe to every topic")
    n.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 20, "matched readers")
    n.spin_for(1.0)  # RustDDS matches rclpy's writers a little after rclpy matches its readers
    for k in range(max(len(m) for _t, m, _r in topics.values())):
        for t, (_ty, m, _rel) in topics.items():
            if k < len(m):
                pubs[t].publish(m[k])  # serialized bytes, published as they are
        n.spin_for(0.05)
    n.spin_for(1.0)
    rec.signal(signal.SIGINT)
    assert rec.wait_exit(20) == 0, rec.output()

    got = read_rosbags(out)
    for t, (_ty, m, _rel) in topics.items():
        assert got.get(t) == m, f"{t}: {len(got.get(t, []))} of {len(m)}, not byte-identical"
    with Reader(out) as r:
        conns = {c.topic: c for c in r.connections}
        for t, (ty, _m, rel) in topics.items():
            c = conns[t]
            assert c.msgtype == ty
            assert c.digest == scene_msgs.TYPESTORE.hash_rihs01(ty)
            assert c.msgdef.data, f"{t}: no message definition in the schema"
            assert c.ext.offered_qos_profiles[0].reliability.name == ("RELIABLE" if rel else "BEST_EFFORT")
        # The definitions embedded as schemas are enough for rosbags to decode.
        from rosbags.typesys import get_types_from_msg, get_typestore, Stores

        store = get_typestore(Stores.EMPTY)
        for c in r.connections:
            store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        img = store.deserialize_cdr(got["/camera/color/image_raw"][0], "sensor_msgs/msg/Image")
        assert (img.width, img.height, img.encoding) == (640, 480, "rgb8")
    assert_info_agrees_with_rosbags(out)


def test_info_agrees_with_rosbags(rosbags_scene):
    path, _msgs = rosbags_scene
    assert_info_agrees_with_rosbags(path)
    assert_info_agrees_with_rosbags(SCENE)
    # The text form names each topic with its type and count.
    r = run_bag("info", path)
    assert r.returncode == 0, r.stderr
    assert "Topic: /camera/color/image_raw" in r.stdout and "Count: 10" in r.stdout


def test_a_killed_recorder_leaves_a_bag_that_opens_with_every_flushed_message(tmp_path, ros_node, bag_proc):
    out = tmp_path / "killed"
    rec = bag_proc("record", "-o", out, "/chatter", "--flush-interval", "0.2")
    n = ros_node("talker")
    pub = n.node.create_publisher(msg_class("std_msgs/msg/String"), "/chatter", rclpy_qos(True, depth=50))
    rec.wait_for(lambda lines: any("recording" in l for l in lines), 20, "the recorder")
    n.spin_until(lambda: pub.get_subscription_count() >= 1, 20, "a matched reader")
    n.spin_for(1.0)
    sent = []
    for k in range(60):
        data = scene_msgs.string(f"message {k}")
        pub.publish(data)
        sent.append(data)
        n.spin_for(0.02)
    n.spin_for(0.6)  # more than the flush interval: everything sent is on disk
    rec.proc.send_signal(signal.SIGKILL)
    rec.wait_exit(10)
    info = info_json(out, verify=True)
    assert info["interrupted"] is True
    assert info["problems"] == [], info["problems"]  # an interrupted recording is not damage
    assert info["message_count"] == len(sent)
    r = run_bag("info", out)
    assert r.returncode == 0 and "interrupted" in r.stdout
    # rosbags cannot open the cut file; repaired, it reads every published message, in order.
    fixed = tmp_path / "repaired"
    r = run_bag("repair", out, "-o", fixed)
    assert r.returncode == 0, r.stderr
    assert read_rosbags(fixed)["/chatter"] == sent
    assert_info_agrees_with_rosbags(fixed)


@pytest.mark.parametrize("with_camera", [False, True], ids=["strings", "strings_and_camera"])
def test_a_recorder_killed_mid_write_loses_at_most_one_second(tmp_path, ros_node, bag_proc, with_camera):
    """Issue 22, with the default --flush-interval (0.5 s): SIGKILL while a 100 Hz string stream
    (alone: what is lost is what the flush timer had not yet written; or with a 10 Hz 640x480
    camera stream, whose frames each fill a chunk) is still being published and written. The cut
    bag opens as interrupted (not damaged), holds a prefix of what was sent on each topic, byte
    for byte, with everything sent more than 1 s before the kill; repaired, rosbags reads the
    same."""
    out = tmp_path / "killed_mid_write"
    String, Image = msg_class("std_msgs/msg/String"), msg_class("sensor_msgs/msg/Image")
    chatter, camera = "/chatter", "/camera/color/image_raw"
    topics = (chatter, camera) if with_camera else (chatter,)
    rec = bag_proc("record", "-o", out, *topics)  # default flush interval
    n = ros_node("mid_write_talker")
    pubs = {chatter: n.node.create_publisher(String, chatter, rclpy_qos(True, depth=200))}
    if with_camera:
        pubs[camera] = n.node.create_publisher(Image, camera, rclpy_qos(True, depth=50))
    rec.wait_for(lambda lines: sum("recording" in l and "topic=" in l for l in lines) >= len(topics), 60,
                 "the recorder to subscribe to every topic")
    n.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 60, "matched readers")
    n.spin_for(1.0)  # RustDDS matches rclpy's writers a little after rclpy matches its readers

    # (topic, bytes, monotonic time publish() returned) of everything published, in order.
    sent: list[tuple[str, bytes, float]] = []

    def publish(topic: str, data: bytes):
        pubs[topic].publish(data)
        sent.append((topic, data, time.monotonic()))

    # Hand-shake: one warm-up message per topic, again until the (live) bag shows each; a
    # warm-up published before the recorder's readers matched is simply not in the bag.
    warm = 0
    deadline = time.monotonic() + 60
    while True:
        publish(chatter, scene_msgs.string(f"warm-up {warm}"))
        if with_camera:
            publish(camera, scene_msgs.image(1000 + warm, 1000 + warm, depth=False, width=64, height=48))
        warm += 1
        n.spin_for(1.5)  # three flush intervals
        live = {t["name"]: t["count"] for t in info_json(out, verify=False)["topics"]}
        if all(live.get(t, 0) >= 1 for t in topics):
            break
        assert time.monotonic() < deadline, f"the recorder wrote none of the warm-ups: {live}\n{rec.output()}"
    n_warm = len(sent)

    # The stream: strings at 100 Hz, [a 640x480 rgb8 frame (~0.9 MB, about one 1 MiB chunk)
    # every 10th tick]; SIGKILL one tick after the 301st string [and 31st frame] went out (while
    # the recorder takes it in and writes it), and the stream goes on for another 0.5 s.
    hz, kill_after, go_on = 100.0, 3.005, 0.5
    frames = [scene_msgs.image(i, 2_000_000_000 + i, depth=False)
              for i in range(int((kill_after + go_on) * hz / 10) + 2)] if with_camera else []
    t0 = time.monotonic()
    t_kill = None
    k = 0
    while True:
        due = t0 + k / hz
        now = time.monotonic()
        if due > now:
            time.sleep(due - now)
        if t_kill is None and time.monotonic() - t0 >= kill_after:
            t_kill = time.monotonic()
            rec.proc.send_signal(signal.SIGKILL)
        if t_kill is not None and time.monotonic() - t_kill >= go_on:
            break
        publish(chatter, scene_msgs.string(f"message {k}"))
        if with_camera and k % 10 == 0:
            publish(camera, frames[k // 10])
        k += 1
    rec.wait_exit(10)
    assert rec.proc.returncode == -signal.SIGKILL

    info = info_json(out, verify=True)
    assert info["interrupted"] is True
    assert info["problems"] == [], info["problems"]  # an interrupted recording is not damage
    held = {t["name"]: t["count"] for t in info["topics"]}
    assert set(held) == set(topics)
    r = run_bag("info", out)
    assert r.returncode == 0 and "interrupted" in r.stdout, r.stdout + r.stderr

    # Repaired, rosbags reads it; what it holds is, per topic, the sent messages from one of
    # the warm-ups on, cut at some message: nothing skipped, reordered or altered.
    fixed = tmp_path / "repaired"
    r = run_bag("repair", out, "-o", fixed)
    assert r.returncode == 0, r.stderr
    got = read_rosbags(fixed)
    assert {t: len(m) for t, m in got.items()} == held
    assert_info_agrees_with_rosbags(fixed)
    lost = {}
    for topic in topics:
        mine = [(data, t) for tp, data, t in sent if tp == topic]
        warmups = sum(1 for tp, _d, _t in sent[:n_warm] if tp == topic)
        kept = got[topic]
        first = next((i for i in range(warmups) if mine[i][0] == kept[0]), None)
        assert first is not None, f"{topic}: the bag does not start with a warm-up message"
        want = [d for d, _t in mine[first:first + len(kept)]]
        assert kept == want, f"{topic}: the {len(kept)} messages in the bag are not the sent ones, in order"
        end = first + len(kept)
        assert end > warmups, f"{topic}: nothing of the stream is in the bag"
        # Data lost: from the first message missing from the bag to the kill.
        lost[topic] = max(0.0, t_kill - mine[end][1]) if end < len(mine) else 0.0
        missing_early = [i for i in range(end, len(mine)) if mine[i][1] < t_kill - 1.0]
        assert not missing_early, (f"{topic}: {len(missing_early)} messages sent more than 1 s before the kill "
                                   f"are not in the bag (lost {lost[topic]:.3f} s)")
    print("\nkilled mid-write: lost " + ", ".join(f"{lost[t]:.3f} s of {t} ({held[t]} kept of "
                                                 f"{sum(tp == t for tp, _d, _t in sent)} sent)" for t in topics))
    assert all(v <= 1.0 for v in lost.values()), lost


def test_the_kept_scene_feeds_the_camera_topics(ros_node, bag_proc):
    from rclpy.serialization import deserialize_message

    meta = info_json(SCENE, verify=False)
    counts = {t["name"]: t["count"] for t in meta["topics"]}
    n = ros_node("perception_stand_in")
    for topic, ty in scene_msgs.CAMERA_TOPICS.items():
        n.subscribe_raw(topic, msg_class(ty), rclpy_qos(False, depth=20))
    p = bag_proc("play", SCENE, "--delay", "2.5", "--rate", "2")
    n.spin_until(lambda: all(len(n.received.get(t, [])) >= counts[t] for t in scene_msgs.CAMERA_TOPICS), 30,
                 "every camera message of the scene")
    assert p.wait_exit(20) == 0, p.output()
    Image = msg_class("sensor_msgs/msg/Image")
    color = deserialize_message(n.received["/camera/color/image_raw"][0][1], Image)
    depth = deserialize_message(n.received["/camera/depth/image_raw"][0][1], Image)
    assert (color.width, color.height, color.encoding, len(color.data)) == (640, 480, "rgb8", 640 * 480 * 3)
    assert (depth.width, depth.height, depth.encoding, len(depth.data)) == (640, 480, "32FC1", 640 * 480 * 4)
    info = deserialize_message(n.received["/camera/color/camera_info"][0][1], msg_class("sensor_msgs/msg/CameraInfo"))
    assert info.k[0] > 0 and info.width == 640


@pytest.fixture(scope="module")
def strings_bag(tmp_path_factory) -> Path:
    """/a and /b at 10 Hz for 2 s (messages "a0".."a19"), /clock at 10 Hz."""
    path = tmp_path_factory.mktemp("strings") / "ab"
    t0 = 1_700_000_000_000_000_000
    msgs = []
    for i in range(20):
        ns = t0 + i * 100_000_000
        msgs.append(("/a", "std_msgs/msg/String", ns, scene_msgs.string(f"a{i}")))
        msgs.append(("/b", "std_msgs/msg/String", ns + 10, scene_msgs.string(f"b{i}")))
        msgs.append(("/clock", "rosgraph_msgs/msg/Clock", ns + 20, scene_msgs.clock(i * 100_000_000)))
    scene_msgs.write_rosbags_bag(path, msgs)
    return path


def test_play_filters_remaps_skips_and_speeds_up(strings_bag, ros_node, bag_proc):
    from rclpy.serialization import deserialize_message

    String = msg_class("std_msgs/msg/String")
    n = ros_node("listener")
    for t in ("/renamed", "/a", "/b"):
        n.subscribe_raw(t, String, rclpy_qos(True, depth=50))
    p = bag_proc("play", strings_bag, "--topics", "/a", "--remap", "/a:=/renamed", "--rate", "2",
                 "--start-offset", "0.5", "--delay", "2.5")
    n.spin_until(lambda: len(n.received.get("/renamed", [])) >= 15, 30, "15 messages on /renamed")
    assert p.wait_exit(20) == 0, p.output()
    n.spin_for(0.3)
    texts = [deserialize_message(raw, String).data for _t, raw in n.received["/renamed"]]
    assert texts == [f"a{i}" for i in range(5, 20)]
    assert n.received["/a"] == [] and n.received["/b"] == []
    # 1.4 s of bag at rate 2: about 0.7 s of wall time.
    times = [t for t, _raw in n.received["/renamed"]]
    span = times[-1] - times[0]
    assert 0.5 < span < 1.0, span


def test_play_loops_and_publishes_the_bag_time_on_clock(strings_bag, ros_node, bag_proc):
    from rclpy.serialization import deserialize_message

    String = msg_class("std_msgs/msg/String")
    Clock = msg_class("rosgraph_msgs/msg/Clock")
    n = ros_node("sim_time_listener")
    n.subscribe_raw("/b", String, rclpy_qos(True, depth=50))
    n.subscribe_raw("/clock", Clock, rclpy_qos(False, depth=50))
    p = bag_proc("play", strings_bag, "--topics", "/b", "--loop", "--clock", "20", "--rate", "4", "--delay", "2.5")
    n.spin_until(lambda: len(n.received.get("/b", [])) >= 30, 30, "a second pass through the bag")
    p.signal(signal.SIGINT)
    assert p.wait_exit(20) == 0, p.output()
    texts = [deserialize_message(raw, String).data for _t, raw in n.received["/b"]]
    assert texts[:30] == [f"b{i}" for i in range(20)] + [f"b{i}" for i in range(10)]
    clocks = [deserialize_message(raw, Clock).clock for _t, raw in n.received["/clock"]]
    ns = [c.sec * 1_000_000_000 + c.nanosec for c in clocks]
    t0 = 1_700_000_000_000_000_010  # the first /b message
    assert len(ns) >= 5
    assert all(t0 <= x <= t0 + 2_000_000_000 for x in ns), ns[:5]


@pytest.mark.parametrize("scene,depth_encoding", [(SCENE, "32FC1"), (RGBD_SCENE, "16UC1")], ids=["ideal", "rgbd"])
def test_foxglove_s_mcap_reader_opens_and_decodes_the_recorded_scene(scene, depth_encoding):
    """The MCAP library Foxglove publishes reads a kept scene's file and decodes every message
    with the ros2msg schemas embedded in it (no ROS installation involved); the rgbd sensor's
    depth as a driver's: 16UC1 millimetres, 0 where there is no reading."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    meta = info_json(scene, verify=False)
    want = {t["name"]: t["count"] for t in meta["topics"]}
    (mcap_file,) = scene.glob("*.mcap")
    with mcap_file.open("rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        assert summary.statistics.message_count == sum(want.values())
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        counts: dict[str, int] = {}
        for _schema, channel, _msg, decoded in r.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/camera/depth/image_raw":
                assert (decoded.width, decoded.height, decoded.encoding) == (640, 480, depth_encoding)
                if depth_encoding == "16UC1":
                    mm = np.frombuffer(bytes(decoded.data), dtype="<u2")
                    assert mm.size == 640 * 480 and 0 < (mm == 0).mean() < 0.2, (mm == 0).mean()
                    assert 600 < np.median(mm[mm > 0]) < 1600, np.median(mm[mm > 0])
        assert counts == want
        assert [m.name for m in r.iter_metadata()] == ["rosbag2"]
