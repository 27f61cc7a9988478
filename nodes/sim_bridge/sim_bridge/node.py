"""The ROS 2 wiring of the sim bridge: parameters, publishers, subscriptions, services, threads.

Threads: the main thread spins the rclpy executor (subscriptions, services, parameter services);
the physics thread owns MuJoCo (model, data, renderer), steps physics locked to the wall clock,
renders and publishes. Callbacks hand work to the physics thread through a queue and, for services,
wait for its answer, so MuJoCo is only ever touched by one thread.
"""
from __future__ import annotations

import array
import base64
import json
import math
import os
import queue
import signal
import sys
import threading
import time
import zlib
from concurrent.futures import Future

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import PoseStamped, TransformStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from tf2_msgs.msg import TFMessage
from trajectory_msgs.msg import JointTrajectory

from . import frames, outcome
from .camera import CameraRenderer, Intrinsics
from .rgbd_sensor import MODELS as CAMERA_MODELS, RgbdSensor
from .model_builder import CAMERA_LINK, CAMERA_NAME, BASE_LINK, ModelConfig
from .scene import SceneError, load_scene
from .sim import HOME_POSITIONS, Simulator
from .trajectory import (WORKSPACE_MAX, WORKSPACE_MIN, TrajectoryError, TrajectoryPoint, TrajectoryRequest,
                         Workspace)
from .urdf import UrdfError

CLOCK_PERIOD = 0.005  # s of sim time: the most between two /clock messages
JOINT_STATE_PERIOD = 0.01  # 100 Hz sim time
HOLDING_PERIOD = 1.0 / 30.0  # 30 Hz sim time
GROUND_TRUTH_PERIOD = 0.1  # 10 Hz sim time
# The objects' true poses, for viewers and the judge: frames GROUND_TRUTH_FRAME/<object id> in
# base_link on their own topic, which no node of the cell reads (it is not /tf).
GROUND_TRUTH_TOPIC = "/sim/ground_truth/tf"
HOLDING_TOPIC = "/sim/ground_truth/holding"  # whether the fingers hold an object: ground truth too
GROUND_TRUTH_FRAME = "ground_truth"
RTF_LOG_PERIOD = 5.0  # s wall
SLOW_LAP = 1.0  # s: a loop iteration longer than this is logged with where its time went
MAX_LAG = 0.25  # s: further behind the wall clock than this, the sim stops trying to catch up

# QoS: commands and state RELIABLE; camera streams sensor-data (BEST_EFFORT, depth 1) since
# large RELIABLE images stall rclpy -> Rust (shared/notes/dds.md); the camera pose is latched.
QOS_STATE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
QOS_SENSOR = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
QOS_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

_D = ModelConfig()
# name -> (default, description, read_only). Read-only parameters take effect at start-up only.
PARAMETERS = {
    "urdf_path": ("", "robot URDF (required)", True),
    "scene": ("", "scene YAML (required); re-read by ~/reset_scene", False),
    "seed": (0, "object size/colour jitter seed (0 = the scene's own seed); read by ~/reset_scene", False),
    "camera_rate_hz": (15.0, "camera frame rate, Hz of sim time", False),
    "camera_enabled": (True, "publish the camera streams; false makes them go silent (a camera fault)", False),
    "camera_width": (_D.camera_width, "image width, px", True),
    "camera_height": (_D.camera_height, "image height, px", True),
    "camera_fovy_deg": (_D.camera_fovy_deg, "vertical field of view, deg", True),
    "camera_model": ("ideal", "ideal: the renders as they are, depth 32FC1 metres; rgbd: what a real RGB-D "
                     "camera delivers, depth noise, holes, colour noise and exposure, depth 16UC1 millimetres "
                     "(rgbd_sensor.py)", True),
    "camera_extrinsic_error": (list(_D.camera_extrinsic_error), "with camera_model rgbd, where the rendering camera "
                               "sits in the optical frame the URDF gives, [x y z m, roll pitch yaw rad]: a "
                               "calibration error the cell is not told of", True),
    "real_time_factor": (1.0, "sim time per wall time; 0 = as fast as possible", False),
    "frame_dir": ("out/frames", "directory for ~/save_frame and periodic frames", False),
    "save_frames_every_s": (0.0, "save a frame every this many s of sim time; 0 = off", False),
    "home_positions": (list(HOME_POSITIONS), "start/reset arm joint angles, rad", True),
    "arm_kp": (list(_D.arm_kp), "arm servo position gains, N m/rad", True),
    "arm_kv": (list(_D.arm_kv), "arm servo velocity gains, N m s/rad", True),
    "arm_armature": (list(_D.arm_armature), "arm joint reflected inertia, kg m^2", True),
    "finger_kp": (_D.finger_kp, "finger servo gain, N/m", True),
    "finger_kv": (_D.finger_kv, "finger servo damping, N s/m", True),
    "finger_force": (_D.finger_force, "default finger force limit (gripper effort overrides), N", True),
    "workspace_min": (list(WORKSPACE_MIN), "lower corner of the box arm trajectories keep the tool-centre point "
                      "in, base_link, m (the executor's default)", True),
    "workspace_max": (list(WORKSPACE_MAX), "upper corner of that box, m", True),
    "nice": (0, "CPU niceness of the simulator's threads, 0-19: above 0 the simulated world yields the cores "
             "to the cell's nodes (on a robot the world takes no CPU from the computer)", True),
    "cpu_idle": (False, "run the simulator's threads under SCHED_IDLE: they get a core only when no other "
                 "thread wants it (stronger than nice 19)", True),
}


def _stamp(t: float) -> TimeMsg:
    sec = int(math.floor(t))
    return TimeMsg(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def _to_request(msg: JointTrajectory) -> TrajectoryRequest:
    pts = []
    for p in msg.points:
        d = p.time_from_start
        pts.append(TrajectoryPoint(d.sec + d.nanosec * 1e-9, list(p.positions),
                                   list(p.velocities) if len(p.velocities) else None,
                                   list(p.effort) if len(p.effort) else None))
    st = msg.header.stamp
    return TrajectoryRequest(list(msg.joint_names), pts, st.sec + st.nanosec * 1e-9)


class StartupError(Exception):
    pass


def lower_priority(nice: int, idle: bool = False) -> None:
    """Raise the niceness of every thread of this process to ``nice``, and with ``idle`` put them
    under SCHED_IDLE (Linux niceness and policy are per thread: rclpy's and the DDS threads exist
    already; the physics and renderer threads, started later, inherit both from the main thread)."""
    if not isinstance(nice, int) or isinstance(nice, bool) or not 0 <= nice <= 19:
        raise StartupError(f"parameter nice must be an integer in [0, 19], got {nice!r}")
    if not isinstance(idle, bool):
        raise StartupError(f"parameter cpu_idle must be a bool, got {idle!r}")
    if nice == 0 and not idle:
        return
    for tid in os.listdir("/proc/self/task"):
        try:
            if os.getpriority(os.PRIO_PROCESS, int(tid)) < nice:
                os.setpriority(os.PRIO_PROCESS, int(tid), nice)
            if idle:
                os.sched_setscheduler(int(tid), os.SCHED_IDLE, os.sched_param(0))
        except ProcessLookupError:  # a thread that ended meanwhile
            pass


class SimBridgeNode(Node):
    def __init__(self):
        super().__init__("sim_bridge")
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        for name, (default, desc, ro) in PARAMETERS.items():
            self.declare_parameter(name, default, ParameterDescriptor(description=desc, read_only=ro))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # The callback sees only later changes: the values given at start-up pass the same check.
        check = self._on_set_parameters([self.get_parameter(n) for n in PARAMETERS])
        if not check.successful:
            raise StartupError(check.reason)
        self.log = self.get_logger()
        p = self._params()
        lower_priority(p["nice"], p["cpu_idle"])
        if not p["urdf_path"]:
            raise StartupError("parameter urdf_path is required (the robot URDF)")
        if not p["scene"]:
            raise StartupError("parameter scene is required (a scene YAML)")
        cfg = ModelConfig(arm_kp=tuple(p["arm_kp"]), arm_kv=tuple(p["arm_kv"]),
                          arm_armature=tuple(p["arm_armature"]), finger_kp=p["finger_kp"],
                          finger_kv=p["finger_kv"], finger_force=p["finger_force"],
                          camera_fovy_deg=p["camera_fovy_deg"], camera_width=p["camera_width"],
                          camera_height=p["camera_height"],
                          camera_extrinsic_error=tuple(p["camera_extrinsic_error"]))
        if p["camera_model"] not in CAMERA_MODELS:
            raise StartupError(f"parameter camera_model must be one of {', '.join(CAMERA_MODELS)}, "
                               f"got {p['camera_model']!r}")
        self._camera_model = p["camera_model"]
        try:
            cfg.validate()  # the extrinsic error too, whichever the model
        except ValueError as e:
            raise StartupError(str(e)) from e
        if self._camera_model == "ideal":  # the bare renders, from exactly where the URDF says
            cfg.camera_extrinsic_error = (0.0,) * 6
        try:
            scene = load_scene(p["scene"], p["seed"])
            workspace = Workspace.from_bounds(p["workspace_min"], p["workspace_max"])
            self.sim = Simulator(p["urdf_path"], scene, cfg, p["home_positions"], workspace=workspace)
        except (UrdfError, SceneError, ValueError) as e:
            raise StartupError(str(e)) from e
        self.intr = Intrinsics.from_fovy(cfg.camera_width, cfg.camera_height, cfg.camera_fovy_deg)
        if self._camera_model == "rgbd":
            self.log.info(f"camera: rgbd sensor model (depth 16UC1 mm), {cfg.camera_extrinsic_error} "
                          "[m, rad] off the URDF's optical frame")
        self.log.info(f"loaded {p['urdf_path']} and scene {p['scene']} "
                      f"({len(scene.objects)} objects: {', '.join(o.id for o in scene.objects)})")
        self.log.info(f"arm trajectories keep the tool-centre point in {workspace.lower.tolist()}.."
                      f"{workspace.upper.tolist()} m and every link above the table")

        self.pub_clock = self.create_publisher(Clock, "/clock", QOS_STATE)
        self.pub_js = self.create_publisher(JointState, "/joint_states", QOS_STATE)
        self.pub_rgb = self.create_publisher(Image, "camera/color/image_raw", QOS_SENSOR)
        self.pub_depth = self.create_publisher(Image, "camera/depth/image_raw", QOS_SENSOR)
        self.pub_rgb_info = self.create_publisher(CameraInfo, "camera/color/camera_info", QOS_SENSOR)
        self.pub_depth_info = self.create_publisher(CameraInfo, "camera/depth/camera_info", QOS_SENSOR)
        self.pub_cam_pose = self.create_publisher(PoseStamped, "camera/pose", QOS_LATCHED)
        self.pub_holding = self.create_publisher(Bool, HOLDING_TOPIC, QOS_STATE)
        self.pub_truth = self.create_publisher(TFMessage, GROUND_TRUTH_TOPIC, QOS_STATE)
        self.create_subscription(JointTrajectory, "/arm_controller/joint_trajectory",
                                 lambda m: self._jobs.put(("arm", m)), QOS_STATE)
        self.create_subscription(JointTrajectory, "/gripper_controller/joint_trajectory",
                                 lambda m: self._jobs.put(("gripper", m)), QOS_STATE)
        self.create_service(Trigger, "~/reset_scene", self._srv_reset)
        self.create_service(Trigger, "~/trial_outcome", self._srv_outcome)
        self.create_service(Trigger, "~/save_frame", self._srv_save_frame)
        self.create_service(Trigger, "~/part_labels", self._srv_part_labels)

        self.stop = threading.Event()
        self.thread_error: str | None = None
        self._renderer: CameraRenderer | None = None
        self._sensor: RgbdSensor | None = None
        self._last_frame = None  # (rgb, depth, sim time)
        self._reanchor = False
        self._thread = threading.Thread(target=self._physics_thread, name="physics", daemon=True)

    # ------------------------------------------------------------------ parameters
    def _params(self) -> dict:
        return {n: self.get_parameter(n).value for n in PARAMETERS}

    def _on_set_parameters(self, params) -> SetParametersResult:
        for prm in params:
            v = prm.value
            if prm.name == "camera_rate_hz" and not (isinstance(v, float) and 0 < v <= 120):
                return SetParametersResult(successful=False, reason="camera_rate_hz must be a float in (0, 120]")
            if prm.name == "real_time_factor" and not (isinstance(v, float) and v >= 0):
                return SetParametersResult(successful=False, reason="real_time_factor must be a float >= 0")
            if prm.name == "save_frames_every_s" and not (isinstance(v, float) and v >= 0):
                return SetParametersResult(successful=False, reason="save_frames_every_s must be a float >= 0")
            if prm.name == "camera_enabled" and not isinstance(v, bool):
                return SetParametersResult(successful=False, reason="camera_enabled must be a bool")
            if prm.name == "seed" and not isinstance(v, int):
                return SetParametersResult(successful=False, reason="seed must be an integer")
        # the workspace corners are checked together: a change of one is checked against the other
        ws = {prm.name: prm.value for prm in params if prm.name in ("workspace_min", "workspace_max")}
        if ws:
            bound = {n: ws[n] if n in ws else self.get_parameter(n).value for n in ("workspace_min", "workspace_max")}
            try:
                Workspace.from_bounds(bound["workspace_min"], bound["workspace_max"])
            except ValueError as e:
                return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ services (executor thread)
    def _call_in_physics(self, fn, timeout: float = 60.0):
        fut: Future = Future()
        self._jobs.put(("call", fn, fut))
        return fut.result(timeout=timeout)

    def _srv_reset(self, request, response):
        p = self._params()
        try:
            scene = load_scene(p["scene"], p["seed"])
            self._call_in_physics(lambda: self._reset(scene))
        except (SceneError, UrdfError, ValueError) as e:
            self.log.error(f"reset_scene refused, the old scene keeps running: {e}")
            response.success, response.message = False, str(e)
            return response
        except Exception as e:  # a timeout or a MuJoCo failure
            self.log.error(f"reset_scene failed: {e!r}")
            response.success, response.message = False, f"reset failed: {e!r}"
            return response
        response.success = True
        response.message = f"loaded {p['scene']} (seed {scene.seed}): {', '.join(o.id for o in scene.objects)}"
        self.log.info(f"reset_scene: {response.message}")
        return response

    def _srv_outcome(self, request, response):
        try:
            out = self._call_in_physics(self.sim.outcome)
            response.success, response.message = True, json.dumps(out)
        except Exception as e:
            response.success, response.message = False, f"outcome failed: {e!r}"
        return response

    def _srv_save_frame(self, request, response):
        try:
            paths = self._call_in_physics(lambda: self._save_frame(fresh=True))
            response.success, response.message = True, json.dumps(paths)
        except Exception as e:
            self.log.error(f"save_frame failed: {e!r}")
            response.success, response.message = False, f"save_frame failed: {e!r}"
        return response

    def _srv_part_labels(self, request, response):
        try:
            out = self._call_in_physics(self._part_labels)
            response.success, response.message = True, json.dumps(out)
        except Exception as e:
            self.log.error(f"part_labels failed: {e!r}")
            response.success, response.message = False, f"part_labels failed: {e!r}"
        return response

    def _part_labels(self) -> dict:
        """Ground truth for judges: the object parts the camera sees now, as labels."""
        if self._renderer is None:
            raise RuntimeError("the camera is off (camera_enabled is false)")
        labels, legend = outcome.part_labels(self.sim.bm, self._renderer.render_segmentation(self.sim.data))
        return {"sim_time": self.sim.time, "width": int(labels.shape[1]), "height": int(labels.shape[0]),
                "legend": legend, "encoding": "uint16 little-endian, row-major, zlib, base64",
                "labels": base64.b64encode(zlib.compress(labels.astype("<u2").tobytes(), 6)).decode()}

    # ------------------------------------------------------------------ physics thread
    def start(self) -> None:
        self._thread.start()

    def join(self, timeout: float = 10.0) -> None:
        self._thread.join(timeout)

    def _reset(self, scene) -> None:
        self.sim.load(scene)  # builds the new model first: on an error the old one runs on untouched
        self._reanchor = True  # the load ran physics (settling): tie sim time to the wall clock anew
        self._make_renderer()
        self._publish_camera_pose()

    def _make_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._renderer = CameraRenderer(self.sim.bm.model, CAMERA_NAME, self.intr.width, self.intr.height)
        if self._camera_model == "rgbd":  # the noise of one scene and seed is the same on every reset
            self._sensor = RgbdSensor(self.intr.fx, np.random.default_rng([self.sim.scene.seed % 2**32, 0x5E75]))

    def _render(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's frame: rgb uint8, depth float32 metres (the sensor's millimetres, with it on)."""
        rgb, depth = self._renderer.render(self.sim.data)
        if self._sensor is None:
            return rgb, depth
        rgb, mm = self._sensor.look(rgb, depth)
        return rgb, mm.astype(np.float32) / 1000.0

    def _save_frame(self, fresh: bool) -> list[str]:
        if fresh or self._last_frame is None:
            rgb, depth = self._render()
            t = self.sim.time
        else:
            rgb, depth, t = self._last_frame
        paths = frames.save_frame(rgb, depth, self._params()["frame_dir"], t)
        self.log.debug(f"saved {paths}")
        return paths

    def _handle_jobs(self) -> None:
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                return
            kind = job[0]
            if kind == "call":
                fn, fut = job[1], job[2]
                try:
                    fut.set_result(fn())
                except Exception as e:
                    fut.set_exception(e)
            else:
                msg = job[1]
                try:
                    req = _to_request(msg)
                    if kind == "arm":
                        moved = self.sim.disturb_once()
                        if moved:
                            self.log.warn(moved)
                        self.sim.command_arm(req)
                    else:
                        self.sim.command_gripper(req)
                    self.log.debug(f"{kind} trajectory accepted: {len(req.points)} points, ends "
                                   f"{req.points[-1].time_from_start:.3f} s after start")
                except TrajectoryError as e:
                    self.log.error(f"{kind} trajectory rejected: {e}")
                except Exception as e:  # a malformed message must not stop the physics
                    self.log.error(f"{kind} trajectory rejected: cannot read it: {e!r}")

    def _physics_thread(self) -> None:
        try:
            self._make_renderer()
            self._publish_camera_pose()
            self._loop()
        except Exception as e:
            self.thread_error = f"physics thread failed: {e!r}"
            self.log.error(self.thread_error)
            self.stop.set()
        finally:
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

    def _loop(self) -> None:
        sim = self.sim
        dt = sim.timestep
        # /clock on whole physics steps, at most CLOCK_PERIOD apart (every 2 steps at dt = 2 ms)
        clock_every = max(1, int(CLOCK_PERIOD / dt + 1e-9)) * dt
        t = sim.time
        next_clock = t
        next_js = t
        next_hold = t
        next_truth = t
        next_cam = t
        next_save = t
        wall0, sim0 = time.monotonic(), t
        rtf_wall, rtf_sim = wall0, t
        rtf_prev = None
        while not self.stop.is_set():
            lap = _Lap()
            self._handle_jobs()
            lap.mark("jobs")
            p_rtf = self.get_parameter("real_time_factor").value
            if rtf_prev is None or p_rtf != rtf_prev or self._reanchor:
                wall0, sim0, rtf_prev, self._reanchor = time.monotonic(), sim.time, p_rtf, False
            t = sim.time
            now = time.monotonic()
            if p_rtf > 0:
                target = sim0 + p_rtf * (now - wall0)
                if target - t > MAX_LAG:  # too far behind: drop the backlog rather than spiral
                    self.log.warn(f"physics {target - t:.2f} s behind the wall clock; skipping ahead")
                    wall0, sim0 = now, t
                    target = t + dt
                if t + dt > target + 1e-12:
                    time.sleep(min(0.002, (t + dt - target) / p_rtf))
                    continue
                n = max(1, min(int((target - t) / dt), 50))
            else:
                n = 10
            for _ in range(n):
                sim.step(1)
                t = sim.time
                if t >= next_clock - 1e-9:
                    self.pub_clock.publish(Clock(clock=_stamp(t)))
                    next_clock = t + clock_every
                if t >= next_js - 1e-9:
                    self._publish_joint_state(t)
                    next_js = max(next_js + JOINT_STATE_PERIOD, t)
                if t >= next_hold - 1e-9:
                    self.pub_holding.publish(Bool(data=sim.holding()))
                    next_hold = max(next_hold + HOLDING_PERIOD, t)
                if t >= next_truth - 1e-9:
                    self._publish_ground_truth(t)
                    next_truth = max(next_truth + GROUND_TRUTH_PERIOD, t)
            lap.mark(f"{n} steps")
            for event in sim.take_events():
                self.log.warn(event)
            if t >= next_cam - 1e-9:
                rate = self.get_parameter("camera_rate_hz").value
                if self.get_parameter("camera_enabled").value:
                    self._publish_camera(t)
                    lap.mark("camera")
                next_cam = max(next_cam + 1.0 / rate, t)
            every = self.get_parameter("save_frames_every_s").value
            if every > 0 and t >= next_save - 1e-9:
                self._save_frame(fresh=False)
                lap.mark("frame saved")
                next_save = max(next_save + every, t)
            elif every <= 0:
                next_save = t
            if lap.wall() > SLOW_LAP:
                self.log.warn(f"physics loop stalled: {lap}")
            now = time.monotonic()
            if now - rtf_wall >= RTF_LOG_PERIOD:
                self.log.info(f"real-time factor {(t - rtf_sim) / (now - rtf_wall):.2f} "
                              f"(sim time {t:.1f} s)")
                rtf_wall, rtf_sim = now, t

    # ------------------------------------------------------------------ publishing
    def _publish_joint_state(self, t: float) -> None:
        js = self.sim.joint_state()
        msg = JointState()
        msg.header.stamp = _stamp(t)
        msg.name = js.names
        msg.position, msg.velocity, msg.effort = js.position, js.velocity, js.effort
        self.pub_js.publish(msg)

    def _publish_ground_truth(self, t: float) -> None:
        msg = TFMessage()
        for oid, (p, q) in self.sim.object_poses().items():
            tf = TransformStamped()
            tf.header.stamp = _stamp(t)
            tf.header.frame_id = BASE_LINK
            tf.child_frame_id = f"{GROUND_TRUTH_FRAME}/{oid}"
            tf.transform.translation.x, tf.transform.translation.y, tf.transform.translation.z = map(float, p)
            r = tf.transform.rotation
            r.w, r.x, r.y, r.z = map(float, q)
            msg.transforms.append(tf)
        self.pub_truth.publish(msg)

    def _camera_info(self, stamp) -> CameraInfo:
        ci = CameraInfo()
        ci.header.stamp = stamp
        ci.header.frame_id = CAMERA_LINK
        ci.width, ci.height = self.intr.width, self.intr.height
        ci.distortion_model = "plumb_bob"
        ci.d = [0.0] * 5
        ci.k = self.intr.K
        ci.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        ci.p = self.intr.P
        return ci

    def _publish_camera(self, t: float) -> None:
        rgb, depth = self._render()
        self._last_frame = (rgb, depth, t)
        stamp = _stamp(t)
        h, w = rgb.shape[:2]
        im = Image()
        im.header.stamp = stamp
        im.header.frame_id = CAMERA_LINK
        im.height, im.width, im.encoding, im.is_bigendian, im.step = h, w, "rgb8", 0, 3 * w
        im.data = array.array("B", rgb.tobytes())
        self.pub_rgb.publish(im)
        dm = Image()
        dm.header.stamp = stamp
        dm.header.frame_id = CAMERA_LINK
        if self._sensor is None:
            dm.height, dm.width, dm.encoding, dm.is_bigendian, dm.step = h, w, "32FC1", 0, 4 * w
            dm.data = array.array("B", depth.astype("<f4").tobytes())
        else:  # as a driver publishes it: millimetres, 0 = no reading (REP-118)
            dm.height, dm.width, dm.encoding, dm.is_bigendian, dm.step = h, w, "16UC1", 0, 2 * w
            dm.data = array.array("B", np.rint(depth * 1000.0).astype("<u2").tobytes())
        self.pub_depth.publish(dm)
        ci = self._camera_info(stamp)
        self.pub_rgb_info.publish(ci)
        self.pub_depth_info.publish(ci)

    def _publish_camera_pose(self) -> None:
        pos, quat = self.sim.camera_pose()
        msg = PoseStamped()
        msg.header.stamp = _stamp(self.sim.time)
        msg.header.frame_id = BASE_LINK
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in pos)
        msg.pose.orientation.w, msg.pose.orientation.x, msg.pose.orientation.y, msg.pose.orientation.z = (
            float(v) for v in quat)
        self.pub_cam_pose.publish(msg)


class _Lap:
    """Where one iteration of the physics loop spent its time: wall and this thread's CPU time
    per part (CPU far below wall: the thread waited, for the GIL, a lock or the scheduler)."""

    def __init__(self):
        self._t0 = self._t = time.monotonic()
        self._c = time.thread_time()
        self._parts: list[str] = []

    def mark(self, what: str) -> None:
        t, c = time.monotonic(), time.thread_time()
        self._parts.append(f"{what} {t - self._t:.2f} s (cpu {c - self._c:.2f} s)")
        self._t, self._c = t, c

    def wall(self) -> float:
        return time.monotonic() - self._t0

    def __str__(self) -> str:
        return f"{self.wall():.2f} s in all: " + ", ".join(self._parts)


def main(argv=None) -> int:
    args = sys.argv if argv is None else argv
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()

    def on_signal(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        node = SimBridgeNode()
    except StartupError as e:
        rclpy.logging.get_logger("sim_bridge").fatal(f"start-up failed: {e}")
        rclpy.try_shutdown()
        return 2
    except Exception as e:  # e.g. a parameter of the wrong type in the params file
        rclpy.logging.get_logger("sim_bridge").fatal(f"start-up failed: {e!r}")
        rclpy.try_shutdown()
        return 2
    node.stop = stop
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.start()
    node.get_logger().info("running")
    rc = 0
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    finally:
        stop.set()
        node.join()
        if node.thread_error:
            rc = 1
        node.get_logger().info("shutting down")
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return rc
