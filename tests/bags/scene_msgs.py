"""Camera-stream messages serialized by rosbags (the independent CDR implementation), and bags
written with rosbags' own writer: what the interop tests and the benchmark feed the cell."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
INF = QosTime(9223372036, 854775807)


def qos(reliable: bool, transient_local: bool = False, depth: int = 10) -> Qos:
    return Qos(QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               INF, INF, QosLiveliness.AUTOMATIC, INF, False)


def _t(ns: int):
    Time = TYPESTORE.types["builtin_interfaces/msg/Time"]
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int, frame: str):
    return TYPESTORE.types["std_msgs/msg/Header"](stamp=_t(ns), frame_id=frame)


def image(i: int, ns: int, depth: bool, width: int = 640, height: int = 480) -> bytes:
    Image = TYPESTORE.types["sensor_msgs/msg/Image"]
    rng = np.random.default_rng(i)
    if depth:
        data = (rng.random((height, width), dtype=np.float32) + 0.5).tobytes()
        msg = Image(header=header(ns, "camera_depth_optical"), height=height, width=width,
                    encoding="32FC1", is_bigendian=0, step=width * 4,
                    data=np.frombuffer(data, dtype=np.uint8))
    else:
        data = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        msg = Image(header=header(ns, "camera_color_optical"), height=height, width=width,
                    encoding="rgb8", is_bigendian=0, step=width * 3, data=data.reshape(-1))
    return bytes(TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/Image"))


def camera_info(ns: int, width: int = 640, height: int = 480) -> bytes:
    CameraInfo = TYPESTORE.types["sensor_msgs/msg/CameraInfo"]
    RoI = TYPESTORE.types["sensor_msgs/msg/RegionOfInterest"]
    f = 525.0
    msg = CameraInfo(header=header(ns, "camera_color_optical"), height=height, width=width,
                     distortion_model="plumb_bob", d=np.zeros(5),
                     k=np.array([f, 0, width / 2, 0, f, height / 2, 0, 0, 1.0]),
                     r=np.eye(3).reshape(-1), p=np.array([f, 0, width / 2, 0, 0, f, height / 2, 0, 0, 0, 1.0, 0]),
                     binning_x=0, binning_y=0,
                     roi=RoI(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
    return bytes(TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


def joint_state(i: int, ns: int) -> bytes:
    JointState = TYPESTORE.types["sensor_msgs/msg/JointState"]
    names = [f"joint_{k}" for k in range(1, 7)] + ["finger"]
    pos = np.array([0.01 * i + k for k in range(7)], dtype=np.float64)
    msg = JointState(header=header(ns, ""), name=names, position=pos, velocity=np.zeros(7), effort=np.zeros(0))
    return bytes(TYPESTORE.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def clock(ns: int) -> bytes:
    Clock = TYPESTORE.types["rosgraph_msgs/msg/Clock"]
    return bytes(TYPESTORE.serialize_cdr(Clock(clock=_t(ns)), "rosgraph_msgs/msg/Clock"))


def string(text: str) -> bytes:
    String = TYPESTORE.types["std_msgs/msg/String"]
    return bytes(TYPESTORE.serialize_cdr(String(data=text), "std_msgs/msg/String"))


CAMERA_TOPICS = {
    "/camera/color/image_raw": "sensor_msgs/msg/Image",
    "/camera/depth/image_raw": "sensor_msgs/msg/Image",
    "/camera/color/camera_info": "sensor_msgs/msg/CameraInfo",
    "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
}


def scene_messages(frames: int = 10, hz: float = 10.0, t0: int = 1_700_000_000_000_000_000,
                   width: int = 640, height: int = 480):
    """(topic, type, log time ns, bytes) of a small camera scene: images and camera info at `hz`,
    joint states and clock at 5x that, in time order."""
    out = []
    period = int(1e9 / hz)
    for i in range(frames):
        ns = t0 + i * period
        out.append(("/camera/color/image_raw", "sensor_msgs/msg/Image", ns, image(i, ns, False, width, height)))
        out.append(("/camera/depth/image_raw", "sensor_msgs/msg/Image", ns + 1000, image(i, ns, True, width, height)))
        out.append(("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", ns + 2000, camera_info(ns, width, height)))
        out.append(("/camera/depth/camera_info", "sensor_msgs/msg/CameraInfo", ns + 3000, camera_info(ns, width, height)))
        for k in range(5):
            sub = ns + k * period // 5 + 5000
            out.append(("/joint_states", "sensor_msgs/msg/JointState", sub, joint_state(i * 5 + k, sub)))
            out.append(("/clock", "rosgraph_msgs/msg/Clock", sub + 1, clock(sub)))
    out.sort(key=lambda m: m[2])
    return out


TOPIC_QOS = {
    "/camera/color/image_raw": qos(False, depth=1),
    "/camera/depth/image_raw": qos(False, depth=1),
    "/camera/color/camera_info": qos(False, depth=1),
    "/camera/depth/camera_info": qos(False, depth=1),
    "/joint_states": qos(True, depth=10),
    "/clock": qos(True, depth=1),
}


def write_rosbags_bag(path: Path, messages, topic_qos=None) -> None:
    """Writes `messages` [(topic, type, ns, bytes)] with rosbags' rosbag2 writer (version 9, MCAP)."""
    topic_qos = topic_qos or {}
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, ty, _ns, _data in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, ty, typestore=TYPESTORE,
                                                offered_qos_profiles=[topic_qos.get(topic, qos(True))])
        for topic, _ty, ns, data in messages:
            w.write(conns[topic], ns, data)
