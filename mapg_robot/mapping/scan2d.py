"""2D planar scans -> one base_link cloud -> KISS-ICP with a wheel prior -> SE(2) OdometryStep.

Messages in, steps out:

    fe = Scan2DFrontEnd(config, StaticTf(load_calibration("ai_worker")), robot)
    for step in fe.steps_from_log("logs/default.mcap"): ...        # offline
    steps = fe.process(topic, deserialized_msg, log_time_ns)       # live / replay: any topic
    steps += fe.finish()                                           # end of stream
    fe.stats                                                       # ScanStats summary

Pipeline per frame:
1. `ScanMerger` (scan_merge.py) pairs the configured LaserScan topics into one base_link frame
   per sweep, each beam stamped, bad beams and stamps counted; the frame's reference time
   (`SensorFrame.stamp_ns`) is its LATEST beam, the time KISS-ICP's own deskew refers to.
2. Deskew (`scan2d.deskew`): `wheel` moves every beam to the reference time with the
   wheel-odometry motion during the sweep (planar_odom.py: SE(2) knots every 20 ms from /odom,
   linear in x, y, yaw between them); `kiss` hands the per-beam times to
   KISS-ICP (constant velocity = the motion prior over the whole sweep, which is only right
   when the sweep spans one frame period); `none`.
   /odom is calibrated first (wheel_calibration.py): its systematic errors (yaw rate bias, turn
   and distance scale, yaw per metre) are estimated online against healthy registrations.
3. KISS-ICP (`KissOdometry(planar=True)`) with the wheel delta since the last frame as the
   motion prior (`last_delta`), result projected to SE(2). A registration that strays more
   than `max_prior_deviation_*` from the prior, or a frame with fewer than `min_points`,
   falls back on the prior (`ok=False`, wheel-sized sigma).
   When the prior's turn is less sure than that gate (`prior_search`): the calibrated wheels' own
   yaw uncertainty over the interval (`WheelCalibration.yaw_sigma`: a gap in the scans with the
   robot standing multiplies the yaw-bias estimate's error by the gap's seconds), the frame is
   first matched correlatively against KISS-ICP's local map over +- 3 sigma of yaw, and a clear
   match that puts the turn beyond the gate replaces the prior (`gap_search.py`). Otherwise the
   registration starts from a prior tens of degrees off and follows it into a wrong, confident
   minimum. Within the gate KISS-ICP corrects the prior itself, as before.

Bad input is counted and put in words (`scan_guard.py`: scans without a valid range, frames with no
mount, dropped stamps); a clock reset restarts the stamp order and the wheel buffer (`new_segment`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.mapping_odom import MappingOdomConfig
from mapg_robot.config.robot import RobotConfig
from mapg_robot.errors import CalibrationError, ConfigError, LogError
from mapg_robot.mapping.odometry_kiss import KissOdometry, project_se2
from mapg_robot.mapping.planar_odom import PlanarOdomBuffer, deskew_wheel
from mapg_robot.mapping.scan_guard import BadOdom, ScanGuard, planar_odom_pose
from mapg_robot.mapping.scan_merge import ScanMerger, ScanStats
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import OdometryStep, SensorFrame
from mapg_robot.mapping.wheel_calibration import WheelCalibration
from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix


def _voxel(points: np.ndarray, size: float) -> np.ndarray:
    if size <= 0 or len(points) == 0:
        return points
    from kiss_icp.voxelization import voxel_down_sample

    return voxel_down_sample(points, size)


class Scan2DFrontEnd:
    """Merged 2D scans + wheel odometry -> SE(2) KISS-ICP odometry steps."""

    def __init__(self, config: MappingOdomConfig | None = None, static_tf: StaticTf | None = None,
                 robot: RobotConfig | None = None):
        self.config = config or MappingOdomConfig()
        c = self.config.scan2d
        self.robot = robot or RobotConfig()
        self.topics = list(c.topics) or [l.topic for l in self.robot.lidars_2d]
        if not self.topics:
            raise ConfigError("no 2D scan topics: set mapping.odom.scan2d.topics or robot.lidars_2d")
        self.odom_topic = c.odom_topic or self.robot.topics.odom
        self.tf_static_topic = c.tf_static_topic or self.robot.topics.tf_static
        self.static_tf = static_tf or StaticTf()
        self.stats = ScanStats()
        self.guard = ScanGuard(self.topics, self.static_tf.base_frame, c.min_points)  # notes(), unusable()
        self.wheel = PlanarOdomBuffer(max_extrapolation_s=0.2)  # calibrated /odom (prior, deskew, wheel factors)
        self.calibration = WheelCalibration(c.wheel_calibration_window_s, enabled=c.wheel_calibration)
        self.merger = ScanMerger(self.topics, self.static_tf, c.pair_tolerance(), self.stats, c.time_increment_s,
                                 self.guard)
        kiss = self.config.kiss.model_copy(update={"deskew": c.deskew == "kiss"})
        self.odometry = KissOdometry(kiss, planar=True)
        self._queue: deque[SensorFrame] = deque()
        self._wheel_last_ns: int | None = None
        self._newest_ns = 0  # newest scan or /odom stamp of this time base: `now` never runs ahead of it
        self._prev: tuple[int, np.ndarray | None] | None = None  # (ref stamp, wheel pose) of the last step
        self._prev_T = np.eye(4)

    # -- streaming -------------------------------------------------------------------------
    def process(self, topic: str, msg: Any, log_time_ns: int | None = None) -> list[OdometryStep]:
        """Feed any message (scans, /odom, /tf_static); returns the steps that became ready."""
        if topic == self.odom_topic:
            try:
                self.add_odom(ns_from_stamp(msg.header.stamp), planar_odom_pose(msg))
            except BadOdom:
                self.stats.bad_odom += 1
        elif topic == self.tf_static_topic:
            for tf in msg.transforms:
                self.static_tf.add(tf.header.frame_id, tf.child_frame_id, transform_to_matrix(tf.transform))
        elif topic in self.topics:
            try:
                self._queue.extend(self.merger.add(topic, msg))
            except CalibrationError:  # a frame (changed mid-log?) with no mount: counted, skipped, noted
                self.stats.unknown_frame += 1
                self.guard.unknown_frame(topic, msg.header.frame_id)
        else:
            return []
        if topic != self.tf_static_topic:
            self._newest_ns = max(self._newest_ns, ns_from_stamp(msg.header.stamp))
        # the log time, but not ahead of the sensors (a live clock or a log time far ahead would skip the wait)
        now = (self._wheel_last_ns or 0) if log_time_ns is None else min(log_time_ns, self._newest_ns or log_time_ns)
        return self._drain(now)

    def add_odom(self, stamp_ns: int, T_odom_base: np.ndarray) -> None:
        last = self.wheel.last_ns
        if last is None or stamp_ns > last:
            T_odom_base = self.calibration.apply(stamp_ns, T_odom_base)
        if self.wheel.add(stamp_ns, T_odom_base):
            self._wheel_last_ns = stamp_ns
        else:
            self.stats.odom_out_of_order += 1

    def finish(self) -> list[OdometryStep]:
        """End of stream: flush unpaired scans and register everything still queued."""
        self._queue.extend(self.merger.flush())
        return self._drain(None)

    def new_segment(self) -> list[OdometryStep]:
        """A clock reset (time_jumps.py): register what came before, restart the stamp order and the wheel
        buffer; poses carry on (the first prior of the new segment is the wheel motion across the reset)."""
        out = self.finish()
        self.merger._last_ns.clear()
        self.wheel = PlanarOdomBuffer(self.wheel.max_extrapolation_ns * 1e-9, self.wheel.keep_ns * 1e-9)
        self.calibration.reset_stream()
        self._wheel_last_ns, self._newest_ns = None, 0
        self.stats.segments += 1
        return out

    def _drain(self, now_ns: int | None) -> list[OdometryStep]:
        wait_ns = int(self.config.scan2d.odom_wait_s * 1e9)
        out = []
        while self._queue:
            f = self._queue[0]
            covered = self._wheel_last_ns is not None and self._wheel_last_ns >= f.stamp_ns
            if not covered and now_ns is not None and now_ns - f.stamp_ns < wait_ns:
                break
            out.append(self.register(self._queue.popleft()))
        return out

    # -- one frame ---------------------------------------------------------------------------
    def register(self, frame: SensorFrame, wheel: PlanarOdomBuffer | None = None) -> OdometryStep:
        """Register one merged frame; `wheel` defaults to the front end's own /odom buffer."""
        t_start = time.perf_counter()
        c = self.config.scan2d
        wheel = self.wheel if wheel is None else wheel
        self.stats.frames += 1
        W_ref = wheel.at(frame.stamp_ns)
        W_ref = project_se2(W_ref) if W_ref is not None else None
        if W_ref is None:
            self.stats.no_wheel += 1
        if self._prev is None:
            self.odometry.reset(W_ref if W_ref is not None else np.eye(4))
        prior = None
        if c.use_motion_prior and self._prev is not None and self._prev[1] is not None and W_ref is not None:
            prior = np.linalg.inv(self._prev[1]) @ W_ref
        cal_sigma = self._cal_yaw_sigma(self._prev[0], frame.stamp_ns) if self._prev is not None else None
        if prior is not None and c.prior_search and cal_sigma is not None:
            prior = self._searched_prior(prior, cal_sigma, frame.points_base)
        finite = np.isfinite(frame.points_base).all(axis=1)
        if not finite.all():  # frames from other callers may carry NaN/inf points
            self.stats.nonfinite_beams += int((~finite).sum())
            ts_f = frame.time_s[finite] if frame.time_s is not None else None
            frame = SensorFrame(frame.stamp_ns, frame.kind, frame.points_base[finite], time_s=ts_f)
        pts = frame.points_base
        if c.deskew == "wheel":
            d = deskew_wheel(frame, wheel)
            pts = d if d is not None else pts
        ok = True
        if len(pts) < c.min_points:
            self.stats.too_few_points += 1
            T = self.odometry.advance(prior if prior is not None else np.eye(4)) if self._prev else self.odometry.pose
            ok = False
        else:
            reg = pts
            if c.slab_half_height > 0:
                h = c.slab_half_height
                reg = np.concatenate([pts, pts + [0, 0, h], pts - [0, 0, h]])
            ts = frame.time_s if c.deskew == "kiss" else None
            if ts is not None and c.slab_half_height > 0:
                ts = np.tile(ts, 3)
            T = self.odometry.register(reg, ts, prior)
            if prior is not None and self._prev is not None:
                dev = self.odometry.prior_deviation
                if (np.linalg.norm(dev[:2, 3]) > c.max_prior_deviation_m
                        or abs(math.atan2(dev[1, 0], dev[0, 0])) > c.max_prior_deviation_rad):
                    self.odometry.override_pose(self._prev_T @ prior)
                    T = self.odometry.pose
                    ok = False
        if ok:
            self.stats.registered += 1
            sigma = np.array([c.sigma_xy, c.sigma_xy, c.sigma_xy, c.sigma_yaw])
        else:
            self.stats.fallback += 1
            sigma = self._fallback_sigma(prior)
        self.calibration.note_step(frame.stamp_ns, T, ok)
        self.stats.wheel_model = {**self.calibration.estimate.as_dict(), "applied": self.calibration.enabled}
        self._prev = (frame.stamp_ns, W_ref)
        self._prev_T = T
        self.stats.seconds += time.perf_counter() - t_start
        W_raw = self.calibration.raw.at(frame.stamp_ns) if W_ref is not None and wheel is self.wheel else None
        return OdometryStep(stamp_ns=frame.stamp_ns, T_odom_base=T, points_base=_voxel(pts, c.points_voxel),
                            T_odom_base_wheel=project_se2(W_raw) if W_raw is not None else W_ref,
                            T_odom_base_wheel_cal=W_ref if W_raw is not None else None,
                            sigma_xyz_yaw=sigma, ok=ok, scan_stamps_ns=frame.scan_stamps_ns,
                            wheel_cal_yaw_sigma=cal_sigma if cal_sigma is not None and W_raw is not None else 0.0)

    def _cal_yaw_sigma(self, t0_ns: int, t1_ns: int) -> float | None:
        """1-sigma (rad) of the calibrated wheels' turn between two stamps (WheelCalibration.yaw_sigma over
        the raw increment), None without raw /odom at both."""
        W0, W1 = self.calibration.raw.at(t0_ns), self.calibration.raw.at(t1_ns)
        if W0 is None or W1 is None:
            return None
        d = np.linalg.inv(W0) @ W1
        return self.calibration.yaw_sigma((t1_ns - t0_ns) * 1e-9, math.atan2(d[1, 0], d[0, 0]), float(d[0, 3]))

    def _searched_prior(self, prior: np.ndarray, sigma: float, points: np.ndarray) -> np.ndarray:
        """The wheel prior, or a correlative match's correction of it when its turn (1-sigma `sigma`) is less
        sure than the registration's gate (module doc)."""
        from mapg_robot.mapping.gap_search import search_prior

        c = self.config.scan2d
        if 3.0 * sigma <= c.max_prior_deviation_rad:
            return prior
        self.stats.prior_searches += 1
        local = self.odometry.local_map_points()
        found = search_prior(prior, sigma, np.linalg.inv(self._prev_T), local, points, c)
        if found is None:
            return prior
        self.stats.prior_corrections += 1
        return found

    def _fallback_sigma(self, prior: np.ndarray | None) -> np.ndarray:
        """A dead-reckoned step: the map-relative error plus the wheel error of the motion."""
        c = self.config.scan2d
        d = float(np.linalg.norm(prior[:2, 3])) if prior is not None else 0.1
        yaw = abs(math.atan2(prior[1, 0], prior[0, 0])) if prior is not None else 0.1
        s_xy = math.hypot(c.sigma_xy, c.wheel_sigma_per_m * d)
        s_yaw = math.hypot(c.sigma_yaw, c.wheel_sigma_yaw_per_rad * yaw + 0.5 * c.wheel_sigma_per_m * d)
        return np.array([s_xy, s_xy, s_xy, s_yaw])

    # -- offline ------------------------------------------------------------------------------
    def steps_from_log(self, path: str | Path) -> Iterator[OdometryStep]:
        """Read a log and yield steps; raises LogError when it holds no usable scans."""
        from mapg_robot.logio.reader import read_messages
        from mapg_robot.msgs import deserialize

        wanted = set(self.topics) | {self.odom_topic, self.tf_static_topic}
        for m in read_messages(path, wanted):
            yield from self.process(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
        yield from self.finish()
        if self.stats.frames == 0 or self.stats.registered == 0:
            why = self.guard.unusable(self.stats)
            raise LogError(f"log {path} has no usable scans on {', '.join(self.topics)}" + (f": {why}" if why else ""))
