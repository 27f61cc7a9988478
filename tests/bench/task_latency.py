"""Task-to-grasp latency benchmark (not a test): where the time goes from a task string to the arm's
first motion, with five objects in view (launch_configs/scenes/knife_cake_clutter.yaml).

Part "sim": the whole cell (full_cell.yaml) in simulation, once per trial and configuration
(SIM_CONFIGS, interleaved: the defaults, GAT threads without spin-waiting, the sim bridge at
niceness 19 or 0 without SCHED_IDLE, GAT at 1 thread, GAT in fp32, every
candidate segmented), each trial in a network namespace of its own
(scripts/netns.sh). Once the nodes have logged `ready:` (after their warm-up) and a
second has passed, a real rclpy client
publishes "cut cake" on /affgrasp/task and times, on its own clock, the executor's statuses
(detected, segmented, grasp chosen), the first JointTrajectory on /arm_controller/joint_trajectory
and the first /joint_states whose arm joints moved by more than 1 mrad (the gripper opens first). The launch stops after the first motion.
At the end of each trial it reads the peak resident memory (VmHWM) of every node process.

Part "replay": no sim; the kept bag of the same scene plays in a loop into the perception nodes
(replay_perception.yaml), and perception_probe runs the task runner's chain (detect, segment,
propose grasps) `--runs` times per configuration: GAT with and without the depth injector, ONNX
Runtime with 1 and 2 threads, the detector's classifier in int8 (default) and fp32, the models'
start-up warm-up on and off. The first run of each launch is reported alone and left out of the
percentiles.

Part "scaling": the whole cell on the same task with 2, 3, 5, 10 and 15 objects in view
(launch_configs/scenes/scaling/knife_cake_N.yaml; "cut cake" needs the knife and the cake, so 2 is
the fewest), with the defaults and with every candidate segmented (SCALING_CONFIGS), `--trials`
launches per scene and row, interleaved; a table and a PNG plot (task_latency_scaling.png) of the
milestones against the objects in view.

Part "idle": the whole cell given no task, once every node is ready: the CPU of each process of the
launch over `--idle-seconds` (utime + stime from /proc) and each node's peak memory, with the
defaults, the camera at 5 Hz, camera frames by unicast and the executor without its sentence
encoder (IDLE_CONFIGS), `--trials` launches per row, interleaved.

Writes out/bench/task_latency.{json,md} and prints the markdown table. Run it through
`scripts/bench.sh task` (private network namespace, set-up included).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch_configs"
SCENE = LAUNCH / "scenes" / "knife_cake_clutter.yaml"
BIN = Path(os.environ.get("AFFGRASP_BIN_DIR", REPO / "target" / "debug"))
sys.path.insert(0, str(REPO / "tests"))
from cell_harness import readers_matched  # noqa: E402
TASK = "cut cake"
# the nodes a sim trial waits for (their `ready:` log line) before it publishes the task
READY_NODES = ["detector", "gat_segmenter", "grasp_proposer", "primitive_executor"]


def log(msg: str):
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


class Launch:
    """affgrasp_launch with its output collected."""

    def __init__(self, launch_file: Path, args: list[str], domain: int):
        self.domain = domain
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.lines: list[str] = []
        self.proc = subprocess.Popen([str(BIN / "affgrasp_launch"), str(launch_file), *args],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                     start_new_session=True)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_up(self, timeout=120.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any("all " in l and " nodes up" in l for l in self.lines):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.2)
        raise RuntimeError("the graph did not come up:\n" + "\n".join(self.lines[-40:]))

    def wait_ready(self, names: list[str], timeout=120.0):
        """Until each named node has logged `ready:` (the detector and the segmenter do so after their
        model warm-up), and a camera_calibrator that runs has published the camera's pose, so that a
        trial times a task on a cell that is up, not its start-up."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            lines = list(self.lines)
            calibrating = any(l.startswith("[camera_calibrator] ") for l in lines) and not any(
                l.startswith("[camera_calibrator] ") and "camera frames unsubscribed" in l for l in lines)
            if not calibrating and all(any(l.startswith(f"[{n}] ") and " ready: " in l for l in lines)
                                       for n in names):
                return
            if self.proc.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError(f"not all of {names} logged ready:\n" + "\n".join(self.lines[-40:]))

    def node_pids(self) -> dict[str, int]:
        """Node processes (children of the launcher), by the launch names in their log prefixes."""
        pids = {}
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                stat = (entry / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
                if ppid != self.proc.pid:
                    continue
                argv = (entry / "cmdline").read_bytes().split(b"\0")
            except (OSError, ValueError, IndexError):
                continue
            words = [a.decode(errors="replace") for a in argv if a]
            name = next((w.split(":=", 1)[1] for w in words if w.startswith("__node:=")), None)
            if name is None:
                name = "sim_bridge" if any(w == "sim_bridge" for w in words) else Path(words[0]).name
            pids[name] = int(entry.name)
        return pids

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


def peak_rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def pct(values: list[float], q: float) -> float:
    """Percentile by linear interpolation between closest ranks (numpy's default)."""
    v = sorted(values)
    if not v:
        return float("nan")
    k = (len(v) - 1) * q / 100
    lo, hi = int(k), min(int(k) + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


# Part sim, side by side: (label, full_cell.yaml arguments); the first is the cell's defaults.
SIM_CONFIGS = [("defaults: sim bridge under SCHED_IDLE at nice 19, GAT 2 threads spin-waiting, model warm-up on 1-8 crops",
                []),
               ("GAT threads sleep when idle (no spin-wait: the default until 2026-12-16, 21:30)", ["gat_spin:=false"]),
               ("sim bridge at nice 19, not SCHED_IDLE (the default until 2026-12-16, 21:30)", ["sim_idle:=false"]),
               ("sim bridge at nice 0, not SCHED_IDLE, no spin-wait (the defaults until 2026-12-16, 20:00)",
                ["sim_nice:=0", "sim_idle:=false", "gat_spin:=false"]),
               ("GAT 1 thread", ["gat_threads:=1"]),
               ("GAT in fp32 (the float graph, not the int8 one)", ["gat_precision:=fp32"]),
               ("every candidate segmented (no skipping of surely named non-tools)", ["gat_skip_non_tools:=false"])]


SCALING = [2, 3, 5, 10, 15]
# Part scaling, side by side: (label, full_cell.yaml arguments); the first is the cell's defaults.
SCALING_CONFIGS = [("defaults", []),
                   ("every candidate segmented", ["gat_skip_non_tools:=false"])]


def scaling_scene(n: int) -> Path:
    return LAUNCH / "scenes" / "scaling" / f"knife_cake_{n}.yaml"


def in_netns(flag: str, job: dict, env_extra: dict | None = None) -> dict:
    """One trial in a network namespace of its own (this script again with `flag`, under
    scripts/netns.sh), so that no trial sees the DDS participants a previous one left behind (and
    that a user's AFFGRASP_NETNS_MULTICAST, or `env_extra`'s, applies to every trial)."""
    env = {k: v for k, v in os.environ.items() if k != "AFFGRASP_NETNS"} | (env_extra or {})
    p = subprocess.run([str(REPO / "scripts" / "netns.sh"), sys.executable, __file__, flag, json.dumps(job)],
                       env=env, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError(f"{flag} failed:\n{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def sim_trial_in_netns(seed: int, args: list[str], scene: Path = SCENE) -> dict:
    return in_netns("--one-sim-trial", {"seed": seed, "args": args, "scene": str(scene)})


def sim_trial(domain: int, seed: int, args: list[str], scene: Path = SCENE) -> dict:
    """One launch of the whole cell; the task published once; times up to the first motion."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory

    l = Launch(LAUNCH / "full_cell.yaml", [f"scene:={scene}", f"seed:={seed}", *args], domain)
    ctx = rclpy.Context()
    try:
        l.wait_up()
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node("task_latency_bench", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        events: dict[str, float] = {}
        q: dict[str, list] = {}  # "last" joint positions seen; "sent": those when the task went out

        def on_status(s):
            kv = {k.key: k.value for k in s.values}
            if kv.get("goal") == "task":
                key = f"{kv.get('stage')}:{kv.get('state')}"
                events.setdefault(key, time.monotonic())
                if kv.get("state") in ("failed", "refused"):
                    events.setdefault("failure", time.monotonic())
                    events["failure_text"] = s.message

        def on_traj(_m):
            events.setdefault("trajectory", time.monotonic())

        def on_joints(m):
            # the arm's joints only: the pick opens the gripper first
            q["last"] = [p for n, p in zip(m.name, m.position) if "finger" not in n]
            if "sent" in q and "moved" not in events:
                if max(abs(a - b) for a, b in zip(q["last"], q["sent"])) > 1e-3:
                    events["moved"] = time.monotonic()

        node.create_subscription(DiagnosticStatus, "/affgrasp/status", on_status, 50)
        node.create_subscription(JointTrajectory, "/arm_controller/joint_trajectory", on_traj, 10)
        node.create_subscription(JointState, "/joint_states", on_joints, 10)
        pub = node.create_publisher(String, "/affgrasp/task", 10)

        def spin_until(pred, timeout, what):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.01)
                if pred():
                    return
            raise RuntimeError(f"timed out waiting for {what}; statuses: {sorted(events)}")

        spin_until(lambda: "last" in q and readers_matched(node, pub), 60, "joint states and the task's readers")
        l.wait_ready(READY_NODES)
        settle = time.monotonic() + 1.0  # the perception nodes take a few camera frames
        spin_until(lambda: time.monotonic() > settle, 5, "")
        q["sent"] = q["last"]
        events["sent"] = time.monotonic()
        pub.publish(String(data=TASK))
        spin_until(lambda: ("moved" in events and "trajectory" in events) or "failure" in events, 60,
                   "the first arm motion")
        if "failure" in events:
            raise RuntimeError(f"the task failed: {events['failure_text']}")
        t0 = events["sent"]
        def ms(key):
            return (events[key] - t0) * 1e3

        result = {
            "detected": ms("detected:done"),
            "segmented": ms("segmented:done"),
            "grasp_chosen": ms("grasp chosen:done"),
            "first_command": ms("trajectory"),
            "first_motion": ms("moved"),
        }
        result["rss_mib"] = {name: peak_rss_mib(pid) for name, pid in l.node_pids().items()}
        node.destroy_node()
        return result
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        l.stop()


# Part idle, side by side: (label, full_cell.yaml arguments, environment); the first is the defaults.
IDLE_CONFIGS = [("defaults: camera at 15 Hz", [], {}),
                ("camera at 5 Hz", ["rate:=5.0"], {}),
                ("camera frames by unicast (AFFGRASP_NETNS_MULTICAST=off)", [], {"AFFGRASP_NETNS_MULTICAST": "off"}),
                ("tasks by the exact parser alone (no sentence encoder in the executor)", ["exact_task_parsing:=true"], {})]


def cpu_ticks(pgid: int) -> dict[str, int]:
    """utime + stime (clock ticks, all threads) of every process in the process group `pgid`, by
    its command name."""
    out: dict[str, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        comm = stat[stat.index("(") + 1:stat.rindex(")")]
        f = stat.rsplit(")", 1)[1].split()
        if int(f[2]) != pgid:  # fields after the name: state, ppid, pgrp, ... utime (12), stime (13)
            continue
        out[f"{comm} ({entry.name})"] = int(f[11]) + int(f[12])
    return out


def idle_trial(domain: int, args: list[str], seconds: float) -> dict:
    """One launch of the whole cell that is given no task: once every node is ready and 3 s have
    passed, the CPU each process of the launch uses over `seconds`, in % of one core."""
    l = Launch(LAUNCH / "full_cell.yaml", [f"scene:={SCENE}", *args], domain)
    try:
        l.wait_up()
        l.wait_ready(READY_NODES)
        time.sleep(3.0)
        names = {pid: name for name, pid in l.node_pids().items()}
        t0, a = time.monotonic(), cpu_ticks(l.proc.pid)
        time.sleep(seconds)
        t1, b = time.monotonic(), cpu_ticks(l.proc.pid)
        rss = {name: peak_rss_mib(pid) for name, pid in l.node_pids().items()}
    finally:
        l.stop()
    hz = os.sysconf("SC_CLK_TCK")
    per = {}
    for key, ticks in b.items():
        pid = int(key.rsplit("(", 1)[1].rstrip(")"))
        name = names.get(pid, "affgrasp_launch" if pid == l.proc.pid else key)
        per[name] = per.get(name, 0.0) + (ticks - a.get(key, 0)) / hz / (t1 - t0) * 100
    return {"cpu_pct": per, "total_pct": sum(per.values()), "rss_mib": rss}


def idle_trial_in_netns(args: list[str], env_extra: dict, seconds: float) -> dict:
    return in_netns("--one-idle-trial", {"args": args, "seconds": seconds}, env_extra)


# (GAT depth injector, GAT precision, ort threads of the segmenter, detector classifier precision,
# model warm-up crops); the first is the cell's default and the base of the ratios
REPLAY_CONFIGS = [(True, "int8", 2, "int8", 8), (True, "fp32", 2, "int8", 8), (True, "int8", 1, "int8", 8),
                  (False, "int8", 2, "int8", 8), (False, "fp32", 2, "int8", 8), (True, "int8", 2, "fp32", 8),
                  (True, "int8", 2, "int8", 0)]


def replay_config(domain: int, depth: bool, gat_precision: str, threads: int, precision: str, warmup: int,
                  runs: int, out_dir: Path) -> dict:
    l = Launch(LAUNCH / "replay_perception.yaml", [f"gat_depth:={str(depth).lower()}", f"gat_threads:={threads}",
                                                   f"gat_precision:={gat_precision}",
                                                   f"detector_precision:={precision}", f"warmup_crops:={warmup}"],
               domain)
    try:
        l.wait_up()
        out = out_dir / f"probe_depth{int(depth)}_{gat_precision}_t{threads}_{precision}_w{warmup}.json"
        p = subprocess.run([str(BIN / "perception_probe"), "--ros-args", "-p", f"task:={TASK}",
                            "-p", f"repeat:={runs + 1}", "-p", f"output:={out}", "-p", "use_sim_time:=true"],
                           env=dict(os.environ, ROS_DOMAIN_ID=str(domain)), capture_output=True, text=True,
                           timeout=600)
        if p.returncode != 0:
            raise RuntimeError(f"perception_probe failed:\n{p.stdout}\n{p.stderr}")
        doc = json.loads(out.read_text())
        rss = {name: peak_rss_mib(pid) for name, pid in l.node_pids().items()}
    finally:
        l.stop()
    measured = doc["runs"][1:]
    crops = measured[0]["crops"]  # the candidates the GAT segmented
    stages = {k: [r["ms"][k] for r in measured] for k in ("detect", "segment", "grasps", "total")}
    stages["segment_per_crop"] = [v / r["crops"] for v, r in zip(stages["segment"], measured)]
    return {"depth": depth, "gat_precision": gat_precision, "threads": threads, "precision": precision,
            "warmup_crops": warmup,
            "runs": len(measured), "crops": crops, "chosen": measured[0]["chosen"], "ms": stages,
            "first_run_ms": doc["runs"][0]["ms"], "rss_mib": rss}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=8, help="whole-cell launches per configuration (part sim)")
    ap.add_argument("--runs", type=int, default=30, help="perception runs per configuration (part replay)")
    ap.add_argument("--parts", default="sim,replay")
    ap.add_argument("--out", type=Path, default=REPO / "out" / "bench")
    ap.add_argument("--idle-seconds", type=float, default=10.0, help="CPU sampling window of part idle")
    ap.add_argument("--one-sim-trial", metavar="JSON", help=argparse.SUPPRESS)  # sim_trial_in_netns
    ap.add_argument("--one-idle-trial", metavar="JSON", help=argparse.SUPPRESS)  # idle_trial_in_netns
    a = ap.parse_args()
    if a.one_sim_trial:
        t = json.loads(a.one_sim_trial)
        print(json.dumps(sim_trial(40 + os.getpid() % 50, t["seed"], t["args"], Path(t["scene"]))))
        return 0
    if a.one_idle_trial:
        t = json.loads(a.one_idle_trial)
        print(json.dumps(idle_trial(40 + os.getpid() % 50, t["args"], t["seconds"])))
        return 0
    parts = a.parts.split(",")
    a.out.mkdir(parents=True, exist_ok=True)
    domain = 40 + os.getpid() % 50
    results: dict = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                                 "processor": platform.processor() or platform.machine()},
                     "task": TASK, "scene": str(SCENE.relative_to(REPO))}
    if "sim" in parts:
        sims = [{"label": label, "args": args, "trials": []} for label, args in SIM_CONFIGS]
        for i in range(a.trials):  # interleaved, so that a change in the machine's load hits every row
            for s in sims:
                log(f"sim trial {i + 1}/{a.trials}: {s['label']}")
                s["trials"].append(sim_trial_in_netns(i + 1, s["args"]))
        results["sim"] = sims
    if "scaling" in parts:
        rows = [{"objects": n, "scene": str(scaling_scene(n).relative_to(REPO)), "label": label, "args": args,
                 "trials": []} for label, args in SCALING_CONFIGS for n in SCALING]
        for i in range(a.trials):
            for row in rows:
                log(f"scaling trial {i + 1}/{a.trials}: {row['objects']} objects in view, {row['label']}")
                row["trials"].append(sim_trial_in_netns(i + 1, row["args"], scaling_scene(row["objects"])))
        results["scaling"] = rows
        plot_scaling(rows, a.out / "task_latency_scaling.png")
    if "idle" in parts:
        idles = [{"label": label, "args": args, "env": env, "trials": []} for label, args, env in IDLE_CONFIGS]
        for i in range(a.trials):
            for x in idles:
                log(f"idle trial {i + 1}/{a.trials}: {x['label']}")
                x["trials"].append(idle_trial_in_netns(x["args"], x["env"], a.idle_seconds))
        results["idle"] = idles
    if "replay" in parts:
        configs = []
        with tempfile.TemporaryDirectory() as tmp:
            for depth, gat_precision, threads, precision, warmup in REPLAY_CONFIGS:
                log(f"replay: GAT depth={depth} {gat_precision}, {threads} ort thread(s), classifier {precision}, "
                    f"warm-up {warmup} crops, {a.runs} runs")
                configs.append(replay_config(domain, depth, gat_precision, threads, precision, warmup, a.runs,
                                             Path(tmp)))
        results["replay"] = configs
    (a.out / "task_latency.json").write_text(json.dumps(results, indent=2))
    md = report(results)
    (a.out / "task_latency.md").write_text(md)
    print(md)
    return 0


MILESTONES = [("detected", "detected"), ("segmented", "segmented"), ("grasp_chosen", "grasp chosen"),
              ("first_command", "first arm trajectory"), ("first_motion", "first arm motion")]


def plot_scaling(rows: list[dict], path: Path) -> None:
    """A PNG line plot (PIL): each milestone's p50 against the objects in view, grasp chosen's p99
    dashed, and the issue's 250 ms line."""
    from PIL import Image, ImageDraw

    w, h, left, right, top, bottom = 760, 460, 70, 250, 30, 50
    configs = list(dict.fromkeys(r["label"] for r in rows))
    defaults = [r for r in rows if r["label"] == configs[0]]
    xs = [r["objects"] for r in defaults]
    series = [(label, [pct([t[key] for t in r["trials"]], 50) for r in defaults], False) for key, label in MILESTONES]
    series.append(("grasp chosen p99", [pct([t["grasp_chosen"] for t in r["trials"]], 99) for r in defaults], True))
    for c in configs[1:]:
        series.append((f"grasp chosen, {c}", [pct([t["grasp_chosen"] for t in r["trials"]], 50)
                                              for r in rows if r["label"] == c], True))
    ymax = max(300.0, max(max(v) for _, v, _ in series)) * 1.1
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)

    def at(x, y):
        return (left + (x - xs[0]) / (xs[-1] - xs[0]) * (w - left - right), h - bottom - y / ymax * (h - top - bottom))

    d.rectangle([left, top, w - right, h - bottom], outline="black")
    for yv in range(0, int(ymax) + 1, 50):
        d.line([at(xs[0], yv), at(xs[-1], yv)], fill=(230, 230, 230))
        d.text((left - 40, at(xs[0], yv)[1] - 6), f"{yv}", fill="black")
    for x in xs:
        d.text((at(x, 0)[0] - 4, h - bottom + 6), str(x), fill="black")
    d.text((left + 150, h - 22), "objects in view; ms from the task's publication (p50)", fill="black")
    d.line([at(xs[0], 250), at(xs[-1], 250)], fill=(200, 0, 0))
    d.text((w - right + 8, at(xs[-1], 250)[1] - 6), "250 ms", fill=(200, 0, 0))
    colours = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (148, 103, 189), (140, 86, 75), (44, 160, 44),
               (127, 127, 127), (23, 190, 207)]
    for k, (label, v, dashed) in enumerate(series):
        pts = [at(x, y) for x, y in zip(xs, v)]
        for a_, b_ in zip(pts, pts[1:]):
            if dashed:
                for f in range(0, 10, 2):
                    p0 = (a_[0] + (b_[0] - a_[0]) * f / 10, a_[1] + (b_[1] - a_[1]) * f / 10)
                    p1 = (a_[0] + (b_[0] - a_[0]) * (f + 1) / 10, a_[1] + (b_[1] - a_[1]) * (f + 1) / 10)
                    d.line([p0, p1], fill=colours[k], width=2)
            else:
                d.line([a_, b_], fill=colours[k], width=2)
        for p_ in pts:
            d.ellipse([p_[0] - 3, p_[1] - 3, p_[0] + 3, p_[1] + 3], fill=colours[k])
        d.line([(w - right + 8, top + 12 + 18 * k), (w - right + 28, top + 12 + 18 * k)], fill=colours[k], width=2)
        d.text((w - right + 34, top + 6 + 18 * k), label, fill="black")
    img.save(path)


def report(r: dict) -> str:
    lines = [f"# Task latency: \"{r['task']}\", {r['scene']} (5 objects in view)", "",
             f"Machine: {r['machine']['cpus']} CPUs, {r['machine']['platform']}.", ""]
    if "sim" in r:
        keys = [("detected", "detected"), ("segmented", "segmented"), ("grasp_chosen", "grasp chosen"),
                ("first_command", "first arm trajectory"), ("first_motion", "first arm motion (joint states)")]
        base = r["sim"][0]["trials"]
        for s in r["sim"]:
            t = s["trials"]
            lines += [f"## Whole cell in simulation, {s['label']} ({len(t)} launches), ms from the task's publication",
                      "", "| milestone | p50 | p99 | min | max | p50 vs the defaults |", "|---|---|---|---|---|---|"]
            for key, label in keys:
                v = [x[key] for x in t]
                ratio = pct(v, 50) / pct([x[key] for x in base], 50)
                lines.append(f"| {label} | {pct(v, 50):.1f} | {pct(v, 99):.1f} | {min(v):.1f} | {max(v):.1f} "
                             f"| {ratio:.2f} |")
            lines.append("")
        t = [x for s in r["sim"] for x in s["trials"]]
        names = sorted({n for x in t for n in x["rss_mib"]})
        lines += ["Peak resident memory per node (VmHWM, MiB, max over launches):", "",
                  "| node | MiB |", "|---|---|"]
        for n in names:
            v = [x["rss_mib"].get(n) for x in t if x["rss_mib"].get(n) is not None]
            lines.append(f"| {n} | {max(v):.0f} |")
    if "scaling" in r:
        rows = r["scaling"]
        base = {row["objects"]: row for row in rows if row["label"] == rows[0]["label"]}
        lines += ["", f"## Objects in view ({len(rows[0]['trials'])} launches per scene and row), ms from the "
                  "task's publication (p50; p99 for grasp chosen)", "",
                  "| objects | configuration | " + " | ".join(label for _, label in MILESTONES)
                  + " | grasp chosen p99 | grasp chosen p50 vs the defaults |",
                  "|---|---|" + "---|" * (len(MILESTONES) + 2)]
        for row in rows:
            t = row["trials"]
            ratio = pct([x["grasp_chosen"] for x in t], 50) / pct([x["grasp_chosen"] for x in base[row["objects"]]["trials"]], 50)
            lines.append(f"| {row['objects']} | {row['label']} | "
                         + " | ".join(f"{pct([x[k] for x in t], 50):.1f}" for k, _ in MILESTONES)
                         + f" | {pct([x['grasp_chosen'] for x in t], 99):.1f} | {ratio:.2f} |")
        lines += ["", "Plot: task_latency_scaling.png."]
    if "idle" in r:
        idles = r["idle"]
        names = sorted({n for x in idles for t in x["trials"] for n in t["cpu_pct"]})
        base = pct([t["total_pct"] for t in idles[0]["trials"]], 50)
        lines += ["", f"## The idle cell (no task; {len(idles[0]['trials'])} launches per row, interleaved), CPU in % "
                  "of one core, median over launches", "",
                  "| configuration | " + " | ".join(names) + " | all | all vs the defaults |",
                  "|---|" + "---|" * (len(names) + 2)]
        for x in idles:
            t = x["trials"]
            total = pct([y["total_pct"] for y in t], 50)
            lines.append(f"| {x['label']} | " + " | ".join(f"{pct([y['cpu_pct'].get(n, 0.0) for y in t], 50):.1f}"
                                                         for n in names)
                         + f" | **{total:.1f}** | {total / base:.2f} |")
        names = sorted({n for x in idles for t in x["trials"] for n in t["rss_mib"]})
        lines += ["", "Peak resident memory of the idle cell per node (VmHWM, MiB, max over launches):", "",
                  "| configuration | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for x in idles:
            lines.append(f"| {x['label']} | " + " | ".join(
                f"{max(t['rss_mib'].get(n) or 0.0 for t in x['trials']):.0f}" for n in names) + " |")
    if "replay" in r:
        c = r["replay"]
        base = c[0]  # the cell's defaults
        lines += ["", f"## Perception replayed from the kept bag, {c[0]['runs']} runs per row, service round trips (ms)",
                  "", "| GAT injector | GAT | ort threads | classifier | warm-up crops | detect p50/p99 "
                  "| segment p50/p99 "
                  "| per crop p50 | grasps p50/p99 | task to grasps p50/p99 | p50 vs the defaults (first row) "
                  "| first run after launch |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for x in c:
            m = x["ms"]
            ratio = pct(m["total"], 50) / pct(base["ms"]["total"], 50)
            lines.append(
                f"| {'on' if x['depth'] else 'off'} | {x['gat_precision']} | {x['threads']} | {x['precision']} "
                f"| {x['warmup_crops']} "
                f"| {pct(m['detect'], 50):.1f} / {pct(m['detect'], 99):.1f} "
                f"| {pct(m['segment'], 50):.1f} / {pct(m['segment'], 99):.1f} | {pct(m['segment_per_crop'], 50):.1f} "
                f"| {pct(m['grasps'], 50):.1f} / {pct(m['grasps'], 99):.1f} | {pct(m['total'], 50):.1f} / "
                f"{pct(m['total'], 99):.1f} | {ratio:.2f} | {x['first_run_ms']['total']:.1f} |")
        lines += ["", f"Crops per scene: {c[0]['crops']} (of the detections but the target, those the GAT segmented). Chosen: "
                  f"{c[0]['chosen']['object_id']}."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
