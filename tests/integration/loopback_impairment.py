"""Packet loss and delay on the network namespace's loopback, for the fault-injection tests.

`tc qdisc ... netem` is the usual tool, but kernels built without `sch_netem` (this project's CI
machines among them: `tc` answers "Specified qdisc kind is unknown") cannot run it. This does the
same with what such kernels have: an iptables NFQUEUE rule hands every packet leaving through `lo`
to this process, which drops a random share of them and lets the others go after a fixed delay
(verdicts out of order, by packet id, over a raw nfnetlink_queue socket: no C library needed).

    python loopback_impairment.py --loss 0.05 --delay-ms 20 [--seed 1]

runs until SIGINT/SIGTERM, then removes its rule and prints what it did as one JSON line. It must
run inside the namespace it impairs (scripts/netns.sh), with CAP_NET_ADMIN there.
"""
from __future__ import annotations

import argparse
import heapq
import json
import os
import random
import select
import signal
import socket
import struct
import subprocess
import sys
import time

NETLINK_NETFILTER = 12
NFNL_SUBSYS_QUEUE = 3
NFQNL_MSG_PACKET, NFQNL_MSG_VERDICT, NFQNL_MSG_CONFIG = 0, 1, 2
NLM_F_REQUEST, NLM_F_ACK = 0x1, 0x4
NLMSG_ERROR = 2
NFQA_CFG_CMD, NFQA_CFG_PARAMS, NFQA_CFG_QUEUE_MAXLEN = 1, 2, 3
NFQNL_CFG_CMD_BIND = 1
NFQNL_COPY_META = 1
NFQA_PACKET_HDR = 1
NFQA_VERDICT_HDR = 2
NF_DROP, NF_ACCEPT = 0, 1

IPTABLES = "iptables-legacy"  # the x_tables backend: kernels without nf_tables have only this


def _attr(kind: int, payload: bytes) -> bytes:
    a = struct.pack("=HH", 4 + len(payload), kind) + payload
    return a + b"\0" * (-len(a) % 4)


def _message(msg: int, queue: int, attrs: bytes, seq: int, flags: int = NLM_F_REQUEST) -> bytes:
    body = struct.pack("=BBH", socket.AF_UNSPEC, 0, socket.htons(queue)) + attrs
    return struct.pack("=IHHII", 16 + len(body), (NFNL_SUBSYS_QUEUE << 8) | msg, flags, seq, 0) + body


def _attrs(data: bytes):
    off = 0
    while off + 4 <= len(data):
        length, kind = struct.unpack_from("=HH", data, off)
        if length < 4:
            return
        yield kind & 0x7FFF, data[off + 4:off + length]
        off += (length + 3) & ~3


class Queue:
    """One nfnetlink queue, bound, copying packet metadata only."""

    def __init__(self, num: int, maxlen: int = 20000):
        self.num = num
        self.sock = socket.socket(socket.AF_NETLINK, socket.SOCK_RAW, NETLINK_NETFILTER)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        self.sock.bind((0, 0))
        self.seq = 0
        self._config(_attr(NFQA_CFG_CMD, struct.pack("!BBH", NFQNL_CFG_CMD_BIND, 0, 0)))
        self._config(_attr(NFQA_CFG_PARAMS, struct.pack("!IB", 0, NFQNL_COPY_META))
                     + _attr(NFQA_CFG_QUEUE_MAXLEN, struct.pack("!I", maxlen)))

    def _config(self, attrs: bytes):
        self.seq += 1
        self.sock.send(_message(NFQNL_MSG_CONFIG, self.num, attrs, self.seq, NLM_F_REQUEST | NLM_F_ACK))
        reply = self.sock.recv(65536)
        _, kind, _, _, _ = struct.unpack_from("=IHHII", reply)
        if kind == NLMSG_ERROR:
            (err,) = struct.unpack_from("=i", reply, 16)
            if err:
                raise OSError(-err, f"nfnetlink_queue config: {os.strerror(-err)}")

    def packets(self) -> list[int]:
        """The ids of the packets that arrived (non-blocking; [] when none)."""
        try:
            data = self.sock.recv(1 << 20, socket.MSG_DONTWAIT)
        except BlockingIOError:
            return []
        ids = []
        off = 0
        while off + 16 <= len(data):
            length, kind = struct.unpack_from("=IH", data, off)
            if length < 16:
                break
            if kind == (NFNL_SUBSYS_QUEUE << 8) | NFQNL_MSG_PACKET:
                for a, payload in _attrs(data[off + 20:off + length]):
                    if a == NFQA_PACKET_HDR:
                        ids.append(struct.unpack_from("!I", payload)[0])
            off += (length + 3) & ~3
        return ids

    def verdict(self, packet_id: int, accept: bool):
        self.seq += 1
        hdr = _attr(NFQA_VERDICT_HDR, struct.pack("!II", NF_ACCEPT if accept else NF_DROP, packet_id))
        self.sock.send(_message(NFQNL_MSG_VERDICT, self.num, hdr, self.seq))


def rule(action: str, queue: int) -> list[str]:
    # --queue-bypass: with no reader bound, packets pass instead of being dropped.
    return [IPTABLES, action, "OUTPUT", "-o", "lo", "-j", "NFQUEUE", "--queue-num", str(queue), "--queue-bypass"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loss", type=float, default=0.05, help="share of packets dropped (0..1)")
    ap.add_argument("--delay-ms", type=float, default=20.0, help="delay of every other packet")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--queue", type=int, default=7)
    a = ap.parse_args(argv)
    if not (0.0 <= a.loss < 1.0) or not (0.0 <= a.delay_ms <= 10_000):
        ap.error("--loss must be in [0, 1) and --delay-ms in [0, 10000]")
    rng = random.Random(a.seed)
    q = Queue(a.queue)
    subprocess.run(rule("-A", a.queue), check=True)
    stop = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: stop.append(1))
    print(f"impairing lo: loss {a.loss:.3f}, delay {a.delay_ms:.1f} ms (queue {a.queue})", flush=True)
    due: list[tuple[float, int]] = []
    delay = a.delay_ms / 1000.0
    seen = dropped = 0
    try:
        while not stop:
            now = time.monotonic()
            while due and due[0][0] <= now:
                q.verdict(heapq.heappop(due)[1], True)
            wait = max(0.0, due[0][0] - now) if due else 0.05
            try:
                select.select([q.sock], [], [], wait)
            except InterruptedError:
                continue
            for pid in q.packets():
                seen += 1
                if rng.random() < a.loss:
                    dropped += 1
                    q.verdict(pid, False)
                else:
                    heapq.heappush(due, (time.monotonic() + delay, pid))
    finally:
        subprocess.run(rule("-D", a.queue), check=False)
        for _, pid in due:
            q.verdict(pid, True)
        print(json.dumps({"packets": seen, "dropped": dropped, "loss": a.loss, "delay_ms": a.delay_ms}),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
