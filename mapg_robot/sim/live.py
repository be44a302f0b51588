"""`mapg sim --live`: the simulated robot on the Zenoh bus, driven by geometry_msgs/Twist.

The base (`base_kinematics.SimBase`) executes Twists from `robot.base.cmd_vel_topic` with the
configured command latency, limits and timeout, and collides with the seeded world. The same
sensor models as the logs publish at the profile's rates with rmw_zenoh keys: the 2D scans
(stamped at their first beam, published when the revolution is complete, with real motion
distortion), /odom + /tf odom->base_link (drifting wheel odometry), /tf_static (re-sent every
`tf_static_period_s`), /clock, detections from the head camera (its RGB-D images only with
`live.rgbd`) and, in the full profile, the 3D lidar. Ground truth: the true pose on
`live.ground_truth_topic` (PoseStamped in `map`), the world as the sidecar JSON on the
queryable `live.scene_graph_key`, and counters (collisions, command age, lag) on
`live.status_key`. World edits (a box dropped in, a muted topic: sim/live_edit.py) on `edit_key(live)`.

Sim time runs `live.rate` times faster than the wall clock; stamps are `t0_ns` (the wall
clock at `run()`) plus sim time. Everything happens on the calling thread; only the Twist
subscriber and the queryables run on Zenoh's threads.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.robot import RobotConfig
from mapg_robot.config.sim import SimConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import se2_matrix, stamp_from_ns
from mapg_robot.msgs.typestore import msg_class
from mapg_robot.sim import rng as streams
from mapg_robot.sim.base_kinematics import CommandQueue, Obstacles, PoseHistory, SimBase
from mapg_robot.sim.live_edit import WorldEdits, edit_key
from mapg_robot.sim.live_status import LiveStatus, Stat
from mapg_robot.sim.motion import Trajectory

COLLISION_GAP_S = 0.5  # contacts closer together than this are one collision
CONTACTS_KEPT = 16  # the newest collisions whose start LiveStatus.contacts describes
GT_TRAJECTORY_HZ = 10.0  # rate of the trajectory in the served scene-graph document
DROP_AFTER_S = 0.5  # a sensor sample this late (and two periods) is dropped so the run keeps to real time


@dataclass
class _Event:
    """A periodic output: sample k is taken at `phase + k * period` and needs the motion up to
    `window` s after it; it is produced on the first physics step that covers that."""

    kind: str
    period: float
    phase: float = 0.0
    window: float = 0.0
    index: int = 0
    rank: int = 1
    k: int = 0

    def stamp(self) -> float:
        return self.phase + self.k * self.period


class LiveSim:
    """The world of `cfg.seed` with one simulated robot on `bus` (a mapg_robot.bus.Bus, which stays
    the caller's to close). `run()` drives it in real time; `advance(t)` steps it by hand."""

    def __init__(self, cfg: SimConfig, robot: RobotConfig, bus, start_pose: tuple[float, float, float] | None = None):
        from mapg_robot.calibration import load_calibration
        from mapg_robot.sim.odometry import WheelOdometry
        from mapg_robot.sim.sensors import SensorSuite
        from mapg_robot.sim.world import build_world, obstacle_polygons

        self.cfg, self.live, self.robot, self.bus = cfg, cfg.live, robot, bus
        self.run_robot = run = cfg.robot_for_run(robot)
        self.settings = s = cfg.sensor_settings(robot)
        self.dt = 1.0 / self.live.physics_rate_hz
        self.world = build_world(cfg.seed, robot.base.footprint_radius, cfg.motion.clearance_margin)
        self.radius = self.live.collision_radius or robot.base.footprint_radius
        self.base = SimBase(robot.base, Obstacles(obstacle_polygons(self.world.layout, self.world.objects)),
                            self.radius, np.zeros(3))
        self.start_pose = self._checked_pose(start_pose or self.live.start_pose or self.world.start_xy_yaw)
        self.base.reset(np.array(self.start_pose))
        self.history = PoseHistory(1.0, self.live.physics_rate_hz)
        self.odom_history = PoseHistory(1.0, self.live.physics_rate_hz)
        self.suite = SensorSuite(cfg, run, load_calibration(robot.id), self.world, self.history)
        self.odom = WheelOdometry(cfg.noise, streams.stream(cfg.seed, streams.STREAM_ODOM))
        self.commands = CommandQueue(self.live.cmd_latency_s, robot.base.cmd_timeout_s)
        self.t, self._step = 0.0, 0  # sim time (s) and index of the last physics step
        self.t0_ns = time.time_ns()
        self._lock = threading.Lock()
        self._last_block_t = -math.inf
        self._in_contact = False
        self._collisions = self._dropped = 0
        self._contacts: list[list[float]] = []
        self._published: dict[str, int] = {}
        self._latency: dict[str, Stat] = {}
        self._gt_rows: list[tuple[float, float, float, float]] = []
        self._clock: Callable[[], float] = lambda: self.t
        self._wall0 = self._cpu0 = None
        self._events = self._schedule()
        self._pubs: dict[str, Any] = {}
        self.edits = WorldEdits(self)
        self.min_clearance_m = self.clearance_m()
        self._record_pose()
        self.gt_paths = self._write_ground_truth()  # before the queryables: a status answer means the map is there
        self._declare()

    # ------------------------------------------------------------------ set-up
    def _checked_pose(self, pose) -> tuple[float, float, float]:
        x, y, yaw = (float(v) for v in pose)
        if not all(map(math.isfinite, (x, y, yaw))):
            raise MapgError(f"the start pose ({x}, {y}, {yaw}) is not finite")
        clearance = self.base.obstacles.clearance(np.array([x, y]))
        x0, y0, x1, y1 = self.world.layout.outline
        if not (x0 < x < x1 and y0 < y < y1) or clearance < self.radius:
            raise MapgError(f"the start pose ({x:g}, {y:g}) puts the robot (radius {self.radius:g} m) into a wall or "
                            f"furniture or outside the apartment (clearance {clearance:.2f} m)")
        return x, y, yaw

    def _schedule(self) -> list[_Event]:
        s, run = self.settings, self.run_robot
        ev = [_Event("physics", self.dt, rank=0), _Event("clock", 1.0 / s.clock_rate_hz),
              _Event("odom", 1.0 / s.odom_rate_hz), _Event("ground_truth", 1.0 / self.live.ground_truth_rate_hz),
              _Event("tf_static", self.live.tf_static_period_s)]
        p = 1.0 / s.scan_rate_hz
        for i in range(len(run.lidars_2d)):  # stamped at the first beam, out once the revolution is done
            ev.append(_Event("scan", p, 0.003 + i * 0.5 * p, p, index=i))
        if run.lidar_3d is not None:
            p = 1.0 / s.lidar_3d_rate_hz
            ev.append(_Event("lidar3d", p, 0.0, p))
        if run.camera is not None and (self.live.rgbd or self.cfg.detector.enabled):
            ev.append(_Event("camera", 1.0 / s.camera_rate_hz, 0.02))
        if self.cfg.head.enabled:  # sim.head: the moving head and lift's /joint_states
            ev.append(_Event("joints", 1.0 / self.cfg.head.rate_hz))
        return ev

    def _declare(self) -> None:
        run, t = self.run_robot, self.run_robot.topics
        outs = [(t.clock, "rosgraph_msgs/msg/Clock"), (t.odom, "nav_msgs/msg/Odometry"), (t.tf, "tf2_msgs/msg/TFMessage"),
                (t.tf_static, "tf2_msgs/msg/TFMessage"), (self.live.ground_truth_topic, "geometry_msgs/msg/PoseStamped")]
        outs += [(l.topic, "sensor_msgs/msg/LaserScan") for l in run.lidars_2d]
        if run.lidar_3d is not None:
            outs.append((run.lidar_3d.topic, "sensor_msgs/msg/PointCloud2"))
        if any(e.kind == "camera" for e in self._events):
            if self.cfg.detector.enabled:
                outs.append((t.detections, "vision_msgs/msg/Detection3DArray"))
            if self.live.rgbd:
                c = run.camera
                outs += [(c.info_topic, "sensor_msgs/msg/CameraInfo"), (c.rgb_topic, "sensor_msgs/msg/Image"),
                         (c.depth_topic, "sensor_msgs/msg/Image")]
        if self.cfg.head.enabled:
            outs.append(("/joint_states", "sensor_msgs/msg/JointState"))
        for topic, msgtype in outs:
            self._pubs[topic] = self.bus.publisher(topic, msgtype)
        from drivers.cmd_vel import subscribe_cmd_vel  # Twist or TwistStamped, whichever a sender uses

        subscribe_cmd_vel(self.bus, self.robot.base.cmd_vel_topic, self._on_twist)
        self.bus.queryable(self.live.scene_graph_key, lambda _k, _p: self.scene_graph())
        self.bus.queryable(self.live.status_key, lambda _k, _p: self.status().to_json())
        self.bus.queryable(edit_key(self.live), lambda _k, p: self.edits.request(json.loads(p or b"{}")))

    def _write_ground_truth(self) -> tuple[Path, Path, Path]:
        from mapg_robot.sim.gt import write_ground_truth

        out = Path(self.live.gt_dir).resolve() / f"apartment_s{self.cfg.seed}_live.mcap"
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            return write_ground_truth(self.world, self._gt_trajectory(), out, self.t0_ns * 1e-9, self.t, GT_TRAJECTORY_HZ)
        except OSError as exc:
            raise MapgError(f"cannot write the live ground truth to {out.parent} ({exc.strerror or exc})") from None

    # ------------------------------------------------------------------ inputs and ground truth
    def _on_twist(self, cmd: Any, _info: Any, _msgtype: str) -> None:
        with self._lock:
            self.commands.push(self._clock(), (cmd.vx, cmd.vy, cmd.wz))

    def _gt_trajectory(self) -> Trajectory:
        rows = np.array(self._gt_rows if len(self._gt_rows) > 1 else self._gt_rows * 2)
        rows[-1, 0] = max(rows[-1, 0], rows[0, 0] + 1e-6)
        return Trajectory(rows[:, 0], rows[:, 1:3], rows[:, 3])

    def scene_graph(self) -> dict[str, Any]:
        """The ground-truth sidecar document (design.md section 6) of the world and of the run so far;
        `occupancy.pgm` is the absolute path of the written PGM."""
        from mapg_robot.sim.gt import gt_document

        with self._lock:
            traj, t = self._gt_trajectory(), self.t
        return gt_document(self.world, traj, self.t0_ns * 1e-9, t, str(self.gt_paths[1]), GT_TRAJECTORY_HZ)

    def status(self) -> LiveStatus:
        with self._lock:
            x, y, yaw = self.base.pose
            last = self.commands.last_arrival
            now = self._clock()
            wall = time.monotonic() - self._wall0 if self._wall0 is not None else 0.0
            cpu = time.process_time() - self._cpu0 if self._cpu0 is not None else 0.0
            return LiveStatus(self.t, self._ns(self.t), (float(x), float(y), float(math.remainder(yaw, 2 * math.pi))),
                              tuple(float(v) for v in self.base.velocity), self.commands.received,
                              None if last is None else self._ns(last), None if last is None else max(0.0, now - last),
                              self._collisions, [list(c) for c in self._contacts], self._in_contact, self._dropped,
                              dict(self._published),
                              {k: v.as_dict() for k, v in self._latency.items()}, wall, cpu, self.clearance_m(),
                              self.min_clearance_m, len(self.edits.boxes), sorted(self.edits.muted))

    def reset(self, pose: tuple[float, float, float] | None = None) -> None:
        """Put the robot at rest at `pose` (default: the start pose), dropping Twists still in flight;
        odometry keeps integrating."""
        p = self._checked_pose(pose or self.start_pose)
        with self._lock:
            self.commands.clear()
            self.base.reset(np.array(p))
            self.history.clear()
            self.history.append(self.t, self.base.pose)
            self._in_contact = False

    # ------------------------------------------------------------------ simulation
    def clearance_m(self) -> float:
        """True distance (m) from the footprint (robot.base.footprint_radius) to the nearest obstacle."""
        return float(self.base.obstacles.clearance(self.base.pose[:2])) - self.robot.base.footprint_radius

    def _ns(self, t: float) -> int:
        return self.t0_ns + int(round(t * 1e9))

    def _record_pose(self) -> None:
        self.history.append(self.t, self.base.pose)
        self.odom_history.append(self.t, self.odom.pose)
        if not self._gt_rows or self.t - self._gt_rows[-1][0] >= 1.0 / GT_TRAJECTORY_HZ - 1e-9:
            self._gt_rows.append((self.t, *self.base.pose))

    def _physics(self) -> None:
        with self._lock:
            target, _ = self.commands.active(self.t)
            speed0 = math.hypot(*self.base.velocity[:2])
            res = self.base.step(target, self.dt)
            self._step += 1
            self.t = self._step * self.dt
            if res.blocked and self.t - self._last_block_t > COLLISION_GAP_S:
                self._collisions += 1
                self._contacts = (self._contacts + [[round(self.t, 3), *(round(float(v), 4) for v in self.base.pose),
                                                     *(float(v) for v in target), round(speed0, 4)]])[-CONTACTS_KEPT:]
            if res.blocked:
                self._last_block_t = self.t
            self._in_contact = res.blocked
            self.odom.update(np.array(res.velocity), self.dt)
            self._record_pose()
            if res.velocity[0] or res.velocity[1]:
                self.min_clearance_m = min(self.min_clearance_m, self.clearance_m())

    def _tick(self, e: _Event) -> int:
        """The physics step (index of its end time) after which sample k of `e` can be produced."""
        if e.kind == "physics":
            return e.k + 1
        return math.ceil((e.stamp() + e.window) / self.dt - 1e-6)

    def _due(self, e: _Event) -> float:
        return self._tick(e) * self.dt

    def advance(self, t_end: float) -> None:
        """Run physics and produce every output due up to sim time `t_end` (s). A sensor sample due
        more than two periods and DROP_AFTER_S before `t_end` is dropped (counted): the run keeps to real time."""
        tick_end = math.floor(t_end / self.dt + 1e-6)
        self.edits.apply_pending()
        while True:
            e = min(self._events, key=lambda ev: (self._tick(ev), ev.rank))
            tick = self._tick(e)
            if tick > tick_end:
                return
            if e.kind == "physics":
                self._physics()
            elif e.kind != "tf_static" and t_end - tick * self.dt > max(2 * e.period, DROP_AFTER_S):
                self._dropped += 1
            else:
                self._emit(e)
            e.k += 1

    def _put(self, topic: str, msg: Any, kind: str, stamp_s: float) -> None:
        if topic in self.edits.muted:
            return
        self._pubs[topic].publish(msg)
        self._published[topic] = self._published.get(topic, 0) + 1
        self._latency.setdefault(kind, Stat()).add(max(0.0, self._clock() - stamp_s))

    def _emit(self, e: _Event) -> None:
        from mapg_robot.msgs.nav import pose_stamped_msg
        from mapg_robot.sim.record import odom_messages

        ts = e.stamp()
        ns, run, topics = self._ns(ts), self.run_robot, self.run_robot.topics
        if e.kind == "clock":
            self._put(topics.clock, msg_class("rosgraph_msgs/msg/Clock")(clock=stamp_from_ns(ns)), e.kind, ts)
        elif e.kind == "odom":
            for topic, _, msg in odom_messages(run, self.odom_history.pose_at(ts)[0], self.odom.velocity, ns):
                self._put(topic, msg, e.kind, ts)
        elif e.kind == "ground_truth":
            x, y, yaw = self.history.pose_at(ts)[0]
            msg = pose_stamped_msg(se2_matrix(x, y, math.remainder(yaw, 2 * math.pi)), ns, run.frames.map)
            self._put(self.live.ground_truth_topic, msg, e.kind, ts)
        elif e.kind == "tf_static":
            self._put(topics.tf_static, self.suite.tf_static(ns), e.kind, ts)
        elif e.kind == "scan":
            self._put(run.lidars_2d[e.index].topic, self.suite.scan(e.index, ts, ns), e.kind, ts)
        elif e.kind == "lidar3d":
            self._put(run.lidar_3d.topic, self.suite.sweep(ts, ns), e.kind, ts)
        elif e.kind == "joints":
            self._put("/joint_states", self.suite.head.joint_states(ts, ns), e.kind, ts)
            if self.cfg.head.publish_tf:
                self._put(topics.tf, self.suite.head.tf(ts, ns), e.kind, ts)
        elif e.kind == "camera":
            if self.live.rgbd:
                frame, msgs = self.suite.camera(ts, ns)
                for topic, _, msg in msgs:
                    self._put(topic, msg, "camera", ts)
            else:
                frame = self.suite.exposure(ts)
            if self.cfg.detector.enabled:
                self._put(topics.detections, self.suite.detections(frame, ns), "detections", ts)

    def run(self, duration_s: float | None = None, should_stop: Callable[[], bool] = lambda: False,
            on_tick: Callable[[LiveStatus], None] | None = None, tick_s: float = 0.25) -> LiveStatus:
        """Run in (scaled) real time until `duration_s` of sim time, or `should_stop()`; stamps start
        at the wall clock now. Returns the final status."""
        rate = self.live.rate
        with self._lock:
            self.t0_ns = time.time_ns() - int(round(self.t * 1e9))
            self._wall0, self._cpu0 = time.monotonic() - self.t / rate, time.process_time()
            wall0 = self._wall0
            self._clock = lambda: (time.monotonic() - wall0) * rate
        next_tick = time.monotonic()
        self.edits.running = True
        try:
            while not should_stop():
                now_sim = self._clock()
                if duration_s is not None and now_sim >= duration_s:
                    self.advance(duration_s)
                    break
                self.advance(now_sim)
                if on_tick is not None and time.monotonic() >= next_tick:
                    on_tick(self.status())
                    next_tick = time.monotonic() + tick_s
                due = min(self._due(e) for e in self._events)
                time.sleep(min(0.05, max(0.0, wall0 + due / rate - time.monotonic())))
        finally:
            self.edits.running = False
            self.edits.apply_pending()
            self.close()
        return self.status()

    def close(self) -> None:
        """Write the ground truth of the run so far (the JSON next to the PGM); idempotent."""
        self._write_ground_truth()
