"""The rosbags side of `cargo bench -p affgrasp_bag`: writes the same camera stream with rosbags'
rosbag2 writer (MCAP, plain and zstd chunks) and reads bags back with rosbags' reader, timing
each. Prints one JSON object.

    python bench_rosbags.py STREAM_FILE WORK_DIR [OUR_BAG ...]

STREAM_FILE (written by the Rust bench): records of
    u32 topic length, topic (utf-8), u32 type length, type, u64 log time ns, u64 size, bytes
"""
from __future__ import annotations

import json
import shutil
import struct
import sys
import time
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore


def load(path: Path):
    data = path.read_bytes()
    out, at = [], 0
    while at < len(data):
        (n,) = struct.unpack_from("<I", data, at)
        at += 4
        topic = data[at:at + n].decode()
        at += n
        (n,) = struct.unpack_from("<I", data, at)
        at += 4
        ty = data[at:at + n].decode()
        at += n
        ns, size = struct.unpack_from("<QQ", data, at)
        at += 16
        out.append((topic, ty, ns, data[at:at + size]))
        at += size
    return out


def write(path: Path, msgs, zstd: bool) -> float:
    store = get_typestore(Stores.ROS2_KILTED)
    inf = QosTime(9223372036, 854775807)
    be = Qos(QosHistory.KEEP_LAST, 1, QosReliability.BEST_EFFORT, QosDurability.VOLATILE, inf, inf,
             QosLiveliness.AUTOMATIC, inf, False)
    if path.exists():
        shutil.rmtree(path)
    t = time.perf_counter()
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if zstd:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w:
        conns = {}
        for topic, ty, ns, data in msgs:
            c = conns.get(topic)
            if c is None:
                c = conns[topic] = w.add_connection(topic, ty, typestore=store, offered_qos_profiles=[be])
            w.write(c, ns, data)
    return time.perf_counter() - t


def read(path: Path) -> tuple[float, int, int]:
    t = time.perf_counter()
    n = size = 0
    with Reader(path) as r:
        for _c, _ns, raw in r.messages():
            n += 1
            size += len(raw)
    return time.perf_counter() - t, n, size


def main():
    stream, work = Path(sys.argv[1]), Path(sys.argv[2])
    ours = [Path(p) for p in sys.argv[3:]]
    msgs = load(stream)
    from importlib.metadata import version

    result = {"messages": len(msgs), "bytes": sum(len(m[3]) for m in msgs), "rosbags_version": version("rosbags")}
    for zstd in (False, True):
        key = "zstd" if zstd else "plain"
        bag = work / f"rosbags_{key}"
        result[f"write_{key}_s"] = min(write(bag, msgs, zstd) for _ in range(2))
        result[f"read_{key}_s"], n, _size = min(read(bag) for _ in range(2))
        assert n == len(msgs)
        result[f"bag_{key}"] = str(bag)
        result[f"size_{key}"] = sum(f.stat().st_size for f in bag.glob("*.mcap"))
    for p in ours:
        s, n, _size = min(read(p) for _ in range(2))
        assert n == len(msgs), (p, n)
        result[f"read_ours_{p.name}_s"] = s
    print(json.dumps(result))


if __name__ == "__main__":
    main()
