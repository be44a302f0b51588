"""A BaseDriver with the collision monitor in front of it (`collision_monitor`, Nav2's collision_monitor).

`send(cmd)` runs one check of `mapg_robot.safety.monitor.CollisionMonitor` on the latest points of
every source and hands the limited command to the real driver, returning what that sent (after its
own clamping). The sources are bus subscriptions: 2D scans (sensor_msgs/LaserScan) and a depth
camera (Image + CameraInfo), each in its own frame, put into base_link with the robot's calibration
(calibration/<robot.id>.yaml; a frame on a moving joint, the head camera, from the URDF at the newest
/joint_states, mapg_robot/safety/extrinsics.py: a sample whose joints are unknown or stale is not used). The Zenoh
callbacks only keep the newest CDR sample; decoding and the check happen in `send`, on the control
loop's thread, and only for samples that are new. A sample that cannot be used (undecodable, a
frame the calibration lacks) is counted and leaves the source's last good points in place, which
then go stale: a source that goes quiet or sends garbage stops the base while it drives. `stop`
always passes at once. Nothing is checked while nothing is sent (an idle base): no log spam then.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np

from drivers.base import BaseCommand
from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import ns_from_stamp
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.safety.extrinsics import SourceExtrinsics
from mapg_robot.safety.monitor import Action, CollisionMonitor
from mapg_robot.safety.points import SourcePoints, depth_points_base, scan_points_base

log = logging.getLogger(__name__)
LOG_EVERY_S = 1.0
LASER_SCAN, IMAGE, CAMERA_INFO = "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
JOINT_STATE = "sensor_msgs/msg/JointState"


class _Latest:
    """The newest undecoded sample of one topic (set on a Zenoh thread, read by `send`)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.cdr: bytes | None = None
        self.recv_ns = 0
        self.seq = 0

    def __call__(self, cdr: bytes, info: Any) -> None:
        with self.lock:
            self.cdr, self.recv_ns, self.seq = cdr, int(info.recv_time_ns), self.seq + 1

    def take(self) -> tuple[bytes | None, int, int]:
        with self.lock:
            return self.cdr, self.recv_ns, self.seq


class _Source:
    """One configured source: its subscriptions and its last good points."""

    def __init__(self, cfg, bus):
        self.cfg = cfg
        self.data, self.info = _Latest(), _Latest()
        self.subs = [bus.subscribe_cdr(cfg.topic, LASER_SCAN if cfg.type == "scan" else IMAGE, self.data)]
        if cfg.type == "depth":
            self.subs.append(bus.subscribe_cdr(cfg.info_topic, CAMERA_INFO, self.info))
        self.points: SourcePoints | None = None
        self.used_seq = 0
        self.bad = 0
        self.last_error: str | None = None
        self.frame: str | None = None  # of the last sample


class MonitoredBaseDriver:
    """`inner` (any BaseDriver) behind the collision monitor of `cfg` (CollisionMonitorConfig), with its
    sources on `bus`. `robot` = RobotConfig (footprint, frames); `calibration` = its Calibration."""

    def __init__(self, inner, cfg, robot, bus, calibration):
        self.inner, self.cfg, self.robot, self.calibration = inner, cfg, robot, calibration
        self.monitor = CollisionMonitor(cfg, robot.base.footprint_radius)
        self.extrinsics = SourceExtrinsics(calibration, robot.frames.base, cfg.joint_state_max_age_s,
                                           mode=cfg.joint_states)
        self._lock = threading.Lock()
        self.sources = [_Source(s, bus) for s in self.monitor.sources]
        self._joint_sub = (bus.subscribe_cdr(cfg.joint_states_topic, JOINT_STATE, self._joint_state)
                           if self.extrinsics.has_moving_joints else None)
        self.bad_joint_states = 0
        self.last: Action | None = None
        self.last_sent_at: float | None = None
        self.changed_ns: int | None = None  # wall clock when the action (or its polygon / source) last changed
        self.checks = 0
        self.counts = {"pass": 0, "slowdown": 0, "stop": 0, "approach": 0}
        self.check_ms_max = self.check_ms_last = 0.0
        self._logged_at = -LOG_EVERY_S

    # ---------------------------------------------------------------- BaseDriver
    def send(self, cmd: BaseCommand, t_s: float | None = None) -> BaseCommand:
        with self._lock:
            t0 = time.perf_counter()
            now = time.time()
            latest = {s.cfg.name: self._update(s) for s in self.sources}
            errors = {s.cfg.name: s.last_error for s in self.sources if s.last_error}
            limited, action = self.monitor.check(BaseCommand(*cmd), latest, now,
                                                 getattr(self.inner, "last_sent", BaseCommand()), errors)
            self.check_ms_last = 1e3 * (time.perf_counter() - t0)  # decoding new samples + the check
            sent = self.inner.send(limited, t_s)
            self.check_ms_max = max(self.check_ms_max, self.check_ms_last)
            self.checks += 1
            self.counts[action.action] += 1
            changed = self.last is None or (action.action, action.polygon, action.source) != (
                self.last.action, self.last.polygon, self.last.source)
            self.last, self.last_sent_at = action, time.monotonic()
            if changed:
                self.changed_ns = time.time_ns()
            say = changed and (action.action == "stop" or time.monotonic() - self._logged_at >= LOG_EVERY_S)
            if say:
                self._logged_at = time.monotonic()
        if say:  # changes only; a stop always, the others at most once a second (a braking base flips zones)
            log.log(logging.INFO if action.action == "pass" else logging.WARNING, "collision monitor: %s (%s)",
                    action.action, action.reason)
        return sent

    def stop(self, t_s: float | None = None) -> BaseCommand:
        return self.inner.stop(t_s)

    @property
    def last_sent(self) -> BaseCommand:
        return self.inner.last_sent

    def __getattr__(self, name: str) -> Any:  # anything else is the real driver's (its topic, publisher)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def close(self) -> None:
        for s in self.sources:
            for sub in s.subs:
                sub.close()
        if self._joint_sub is not None:
            self._joint_sub.close()
        self.inner.close()

    # ---------------------------------------------------------------- state
    def collision_state(self) -> dict[str, Any]:
        """For the control state JSON: what the last check let through, counters, source ages."""
        with self._lock:
            now = time.time()
            a = self.last
            doc: dict[str, Any] = {"enabled": True, "checks": self.checks, "counts": dict(self.counts),
                                   "check_ms": round(self.check_ms_last, 3),
                                   "check_ms_max": round(self.check_ms_max, 3),
                                   "since_ns": self.changed_ns,
                                   "last_check_age_s": None if self.last_sent_at is None
                                   else round(time.monotonic() - self.last_sent_at, 3)}
            doc.update(a.to_json() if a is not None else {"action": None})
            err = next((s.last_error for s in self.sources if a is not None and s.cfg.name == a.source), None)
            if err:
                doc["source_error"] = err
            doc["sources"] = {s.cfg.name: {"age_s": None if s.points is None else round(now - s.points.stamp_s, 3),
                                           "points": 0 if s.points is None else int(len(s.points.points_base)),
                                           "bad": s.bad, **({"error": s.last_error} if s.last_error else {}),
                                           **({"pose": self.extrinsics.pose_source(s.frame)} if s.frame else {})}
                              for s in self.sources}
            return doc

    # ---------------------------------------------------------------- decoding
    def _update(self, s: _Source) -> SourcePoints | None:
        cdr, recv_ns, seq = s.data.take()
        if cdr is None or seq == s.used_seq:
            return s.points
        s.used_seq = seq
        try:
            msg = deserialize(cdr, LASER_SCAN if s.cfg.type == "scan" else IMAGE)
            stamp_s, s.frame = self._stamp_s(ns_from_stamp(msg.header.stamp), recv_ns), msg.header.frame_id
            T = self.extrinsics.T(msg.header.frame_id, stamp_s)  # CalibrationError names an unknown frame
            if s.cfg.type == "scan":
                pts = scan_points_base(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max, T)
            else:
                pts = self._depth(s, msg, T)
        except Exception as exc:  # a bad sample: counted, the last good points stay (and go stale)
            s.bad += 1
            s.last_error = f"a sample on {s.cfg.topic} was not used: {exc}"
            return s.points
        s.points, s.last_error = SourcePoints(pts, stamp_s), None  # the state says what holds now; `bad` counts
        return s.points

    def _joint_state(self, cdr: bytes, info: Any) -> None:
        """A JointState (Zenoh thread): the moving joints' positions, for sources on the head or lift."""
        try:
            msg = deserialize(cdr, JOINT_STATE)
            self.extrinsics.joint_state(list(msg.name), [float(q) for q in msg.position],
                                        self._stamp_s(ns_from_stamp(msg.header.stamp), int(info.recv_time_ns)))
        except Exception:  # noqa: BLE001 - a bad message: counted; its sources' samples go unused, then stale
            self.bad_joint_states += 1

    def _depth(self, s: _Source, msg: Any, T_base_cam: np.ndarray) -> np.ndarray:
        from mapg_robot.msgs.sensors import camera_info_K, depth_to_metres

        info_cdr, _, _ = s.info.take()
        if info_cdr is None:
            raise MapgError(f"no CameraInfo on {s.cfg.info_topic} yet")
        info = deserialize(info_cdr, CAMERA_INFO)
        K = camera_info_K(info)
        depth = depth_to_metres(msg)
        if (int(info.height), int(info.width)) not in (depth.shape, (0, 0)) or not (K[0, 0] > 0 and K[1, 1] > 0):
            raise MapgError(f"the depth image ({depth.shape[1]}x{depth.shape[0]}) does not match its CameraInfo")
        c = s.cfg
        return depth_points_base(depth, K, T_base_cam, c.target_points, c.min_height_m, c.max_height_m, c.max_range_m)

    def _stamp_s(self, stamp_ns: int, recv_ns: int) -> float:
        """The sample's time on the wall clock: its header stamp when plausible (a live robot), else receipt."""
        if stamp_ns > 0 and abs(recv_ns - stamp_ns) * 1e-9 <= self.cfg.clock_tolerance_s:
            return stamp_ns * 1e-9
        return recv_ns * 1e-9


def monitored(inner, cfg, robot, bus, calibration=None):
    """`inner` behind the monitor when `cfg.enabled` (calibration: loaded for robot.id), else `inner`."""
    if not cfg.enabled:
        return inner
    if calibration is None:
        from mapg_robot.calibration import load_calibration

        calibration = load_calibration(robot.id)
    try:
        return MonitoredBaseDriver(inner, cfg, robot, bus, calibration)
    except Exception:
        inner.close()
        raise

