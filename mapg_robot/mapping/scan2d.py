"""2D planar scans -> one base_link cloud -> KISS-ICP with a wheel prior -> SE(2) OdometryStep.

Messages in, steps out:

    fe = Scan2DFrontEnd(config, StaticTf(load_calibration("ai_worker")), robot)
    for step in fe.steps_from_log("logs/default.mcap"): ...        # offline
    steps = fe.process(topic, deserialized_msg, log_time_ns)       # live / replay: any topic
    steps += fe.finish()                                           # end of stream
    fe.stats                                                       # ScanStats summary

Pipeline per frame:
1. `ScanMerger` pairs the configured LaserScan topics (the AI Worker's left/right lidars
   arrive half a period apart) greedily in arrival order: a scan joins the pending scans
   of the other topics when all stamps lie within `pair_tolerance` (default half a period);
   a second scan of the same topic, or a partner too far away, flushes the pending ones
   alone (`singles`). Each beam i is stamped `stamp + i * time_increment`; NaN/inf and
   out-of-range beams, empty scans, out-of-order and duplicated stamps are dropped and
   counted. The frame's reference time (`SensorFrame.stamp_ns`) is its LATEST beam, the
   time KISS-ICP's own deskew refers to.
2. Deskew (`scan2d.deskew`): `wheel` moves every beam to the reference time with the
   wheel-odometry motion during the sweep (SE(2) knots every 20 ms from /odom, linear in
   x, y, yaw between them; `PlanarOdomBuffer`); `kiss` hands the per-beam times to
   KISS-ICP (constant velocity = the motion prior over the whole sweep, which is only right
   when the sweep spans one frame period); `none`.
3. KISS-ICP (`KissOdometry(planar=True)`) with the wheel delta since the last frame as the
   motion prior (`last_delta`), result projected to SE(2). A registration that strays more
   than `max_prior_deviation_*` from the prior, or a frame with fewer than `min_points`,
   falls back on the prior (`ok=False`, wheel-sized sigma).

Bad input is counted and put in words (`scan_guard.py`: scans without a valid range, frames with no
mount, dropped stamps); a clock reset restarts the stamp order and the wheel buffer (`new_segment`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.mapping_odom import MappingOdomConfig
from mapg_robot.config.robot import RobotConfig
from mapg_robot.errors import CalibrationError, ConfigError, LogError
from mapg_robot.mapping.odometry_kiss import KissOdometry, project_se2
from mapg_robot.mapping.scan_guard import BadOdom, ScanGuard, planar_odom_pose
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import OdometryStep, SensorFrame
from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix

_KNOT_S = 0.02


@dataclass
class ScanStats:
    """What the 2D front end saw, kept, dropped and fell back on (nothing is dropped silently)."""

    scans: int = 0
    pairs: int = 0
    singles: int = 0  # a scan whose partner never came within the tolerance (dropout)
    empty_scans: int = 0
    nonfinite_beams: int = 0  # NaN / inf ranges (inf = no return, REP-117)
    out_of_range_beams: int = 0
    out_of_order: int = 0
    duplicates: int = 0
    frames: int = 0
    registered: int = 0
    fallback: int = 0  # steps taken from the wheel prior (ok=False)
    too_few_points: int = 0
    no_wheel: int = 0  # frames without wheel odometry for the prior / deskew
    odom_out_of_order: int = 0
    bad_odom: int = 0  # /odom with a NaN position or a zero quaternion
    unknown_frame: int = 0  # scans skipped: their frame has no transform to the base (scan_guard.py)
    segments: int = 1  # time bases: a clock reset starts a new one (new_segment)
    seconds: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


@dataclass
class _Scan:
    stamp_ns: int
    points_base: np.ndarray  # (N, 3)
    dt_s: np.ndarray  # (N,) beam time after stamp


def scan_to_base(msg: Any, T_base_sensor: np.ndarray, stats: ScanStats | None = None,
                 time_increment_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(points_base (N, 3), dt_s (N,)) of a LaserScan's valid beams; beam i is taken at stamp + i * time_increment.

    `time_increment_s` overrides the message's value (None = trust the message).
    """
    r = np.asarray(msg.ranges, dtype=np.float64)
    idx = np.arange(len(r))
    finite = np.isfinite(r)
    ok = finite & (r >= msg.range_min) & (r <= msg.range_max) & (r > 0)
    if stats is not None:
        stats.nonfinite_beams += int((~finite).sum())
        stats.out_of_range_beams += int((finite & ~ok).sum())
    a = msg.angle_min + msg.angle_increment * idx[ok]
    p_sensor = np.stack([r[ok] * np.cos(a), r[ok] * np.sin(a), np.zeros(len(a)), np.ones(len(a))])
    p_base = (T_base_sensor @ p_sensor)[:3].T
    ti = float(msg.time_increment) if time_increment_s is None else float(time_increment_s)
    ti = ti if math.isfinite(ti) and ti >= 0 else 0.0
    return p_base, idx[ok] * ti


class ScanMerger:
    """Pairs scans of several topics by nearest stamp into one SensorFrame in base_link."""

    def __init__(self, topics: list[str], static_tf: StaticTf, tolerance_s: float, stats: ScanStats,
                 time_increment_s: float | None = None, guard: ScanGuard | None = None):
        self.topics = list(topics)
        self.static_tf = static_tf
        self.tolerance_ns = int(tolerance_s * 1e9)
        self.stats = stats
        self.time_increment_s = time_increment_s
        self.guard = guard  # told of every scan taken (ranges per topic, for the notes)
        self._pending: dict[str, _Scan] = {}
        self._last_ns: dict[str, int] = {}
        self._T_base: dict[str, np.ndarray] = {}

    def add(self, topic: str, msg: Any) -> list[SensorFrame]:
        stamp = ns_from_stamp(msg.header.stamp)
        last = self._last_ns.get(topic)
        if last is not None and stamp <= last:
            if stamp == last:
                self.stats.duplicates += 1
            else:
                self.stats.out_of_order += 1
            return []
        self._last_ns[topic] = stamp
        self.stats.scans += 1
        frame_id = msg.header.frame_id
        if frame_id not in self._T_base:
            self._T_base[frame_id] = self.static_tf.T_base(frame_id)  # CalibrationError names the frame
        pts, dt = scan_to_base(msg, self._T_base[frame_id], self.stats, self.time_increment_s)
        if len(pts) == 0:
            self.stats.empty_scans += 1
        if self.guard is not None:
            self.guard.scan(topic, stamp, len(pts), msg)
        out: list[SensorFrame] = []
        if topic in self._pending:
            out += self.flush()
        far = [t for t, s in self._pending.items() if abs(stamp - s.stamp_ns) > self.tolerance_ns]
        if far:
            out += self.flush()
        self._pending[topic] = _Scan(stamp, pts, dt)
        if len(self._pending) == len(self.topics):
            out += self._emit()
        return out

    def flush(self) -> list[SensorFrame]:
        """Emit the pending scans without waiting for their partners."""
        if not self._pending:
            return []
        if len(self.topics) > 1:
            self.stats.singles += len(self._pending)
        return self._emit(count_pair=False)

    def _emit(self, count_pair: bool = True) -> list[SensorFrame]:
        scans = list(self._pending.values())
        self._pending.clear()
        if count_pair and len(scans) > 1:
            self.stats.pairs += 1
        # integer nanoseconds: a float64 holds an absolute stamp only to ~256 ns
        t_abs = np.concatenate([s.stamp_ns + np.round(s.dt_s * 1e9).astype(np.int64) for s in scans])
        ref_ns = int(t_abs.max()) if t_abs.size else max(s.stamp_ns for s in scans)
        pts = np.concatenate([s.points_base for s in scans]) if t_abs.size else np.zeros((0, 3))
        return [SensorFrame(stamp_ns=ref_ns, kind="scan2d", points_base=pts, time_s=(t_abs - ref_ns).astype(np.float64) * 1e-9,
                            scan_stamps_ns=tuple(sorted(s.stamp_ns for s in scans)))]


def _xy_yaw(T: np.ndarray) -> tuple[float, float, float]:
    return float(T[0, 3]), float(T[1, 3]), float(math.atan2(T[1, 0], T[0, 0]))


class PlanarOdomBuffer:
    """Wheel odometry as SE(2) samples (x, y, unwrapped yaw) with vectorised linear interpolation.

    The 2D front end's fast path: `tf_buffer.PoseBuffer` interpolates one full SE(3) pose per
    call (SLERP), ~0.6 ms each, too slow for per-beam deskew. Roll/pitch of /odom are ignored
    (a planar base). Out-of-order samples are dropped and counted.
    """

    def __init__(self, max_extrapolation_s: float = 0.2, keep_s: float = 120.0):
        self._t = np.zeros(1024, dtype=np.int64)
        self._v = np.zeros((1024, 3))
        self._n = 0
        self.max_extrapolation_ns = int(max_extrapolation_s * 1e9)
        self.keep_ns = int(keep_s * 1e9)
        self.dropped_out_of_order = 0

    def __len__(self) -> int:
        return self._n

    @property
    def last_ns(self) -> int | None:
        return int(self._t[self._n - 1]) if self._n else None

    def add(self, stamp_ns: int, T_odom_base: np.ndarray) -> bool:
        if self._n and stamp_ns <= self._t[self._n - 1]:
            self.dropped_out_of_order += 1
            return False
        x, y, yaw = _xy_yaw(T_odom_base)
        if self._n:
            prev = self._v[self._n - 1, 2]
            yaw = prev + (yaw - prev + math.pi) % (2 * math.pi) - math.pi
        if self._n == len(self._t):
            old = self._t[: self._n] >= stamp_ns - self.keep_ns
            k = int(np.argmax(old)) if old.any() else self._n
            k = max(0, k - 1)
            self._t[: self._n - k], self._v[: self._n - k] = self._t[k: self._n].copy(), self._v[k: self._n].copy()
            self._n -= k
            if self._n > len(self._t) // 2:
                self._t = np.concatenate([self._t, np.zeros_like(self._t)])
                self._v = np.concatenate([self._v, np.zeros_like(self._v)])
        self._t[self._n] = stamp_ns
        self._v[self._n] = (x, y, yaw)
        self._n += 1
        return True

    def xy_yaw(self, stamps_ns: np.ndarray) -> np.ndarray | None:
        """(K, 3) x, y, yaw at the stamps; None if any lies outside the samples (+ extrapolation tolerance)."""
        if self._n == 0:
            return None
        t = self._t[: self._n]
        q = np.asarray(stamps_ns, dtype=np.int64)
        if q.min() < t[0] - self.max_extrapolation_ns or q.max() > t[-1] + self.max_extrapolation_ns:
            return None
        # only the samples around the queries (the buffer holds minutes); same reference t[0], so the
        # interpolation is the whole buffer's, bit for bit
        lo = max(int(np.searchsorted(t, q.min(), side="right")) - 1, 0)
        hi = min(int(np.searchsorted(t, q.max(), side="left")) + 1, self._n)
        tf = (t[lo:hi] - t[0]).astype(np.float64)
        qf = (q - t[0]).astype(np.float64)
        v = self._v[lo:hi]
        return np.stack([np.interp(qf, tf, v[:, k]) for k in range(3)], axis=1)

    def _one(self, stamp_ns: int) -> np.ndarray | None:
        """xy_yaw of a single stamp without the array machinery: np.interp's arithmetic for one query
        (left / right clamp, the exact sample, slope * (x - x_j) + y_j), so the same values bit for bit."""
        n, t = self._n, self._t
        if n == 0 or not t[0] - self.max_extrapolation_ns <= stamp_ns <= t[n - 1] + self.max_extrapolation_ns:
            return None
        j = int(np.searchsorted(t[:n], stamp_ns, side="right")) - 1
        if j < 0:
            return self._v[0].copy()
        if j >= n - 1:
            return self._v[n - 1].copy()
        t0 = int(t[0])
        x, x0, x1 = float(int(stamp_ns) - t0), float(int(t[j]) - t0), float(int(t[j + 1]) - t0)
        if x == x0:
            return self._v[j].copy()
        y0, y1 = self._v[j], self._v[j + 1]
        return np.array([(float(y1[k]) - float(y0[k])) / (x1 - x0) * (x - x0) + float(y0[k]) for k in range(3)])

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """4x4 T_odom_base at `stamp_ns` (planar), or None."""
        v = self._one(int(stamp_ns))
        if v is None:
            return None
        v = v[None, :]
        T = np.eye(4)
        c, s = math.cos(v[0, 2]), math.sin(v[0, 2])
        T[:2, :2] = [[c, -s], [s, c]]
        T[:2, 3] = v[0, :2]
        return T


def deskew_wheel(frame: SensorFrame, wheel: PlanarOdomBuffer) -> np.ndarray | None:
    """Points of `frame` moved to its reference time with the wheel motion during the sweep; None without odometry."""
    if frame.time_s is None or len(frame.points_base) == 0 or np.ptp(frame.time_s) <= 0:
        return frame.points_base
    t0 = float(frame.time_s.min())
    n = max(2, int(math.ceil(-t0 / _KNOT_S)) + 1)
    knots = np.linspace(t0, 0.0, n)
    v = wheel.xy_yaw(frame.stamp_ns + np.round(knots * 1e9).astype(np.int64))
    if v is None:
        return None
    # knot poses relative to the reference (last knot): T_ref^-1 T_k in SE(2)
    dx, dy = v[:, 0] - v[-1, 0], v[:, 1] - v[-1, 1]
    c0, s0 = math.cos(v[-1, 2]), math.sin(v[-1, 2])
    rx, ry, rth = c0 * dx + s0 * dy, -s0 * dx + c0 * dy, v[:, 2] - v[-1, 2]
    x = np.interp(frame.time_s, knots, rx)
    y = np.interp(frame.time_s, knots, ry)
    th = np.interp(frame.time_s, knots, rth)
    c, s = np.cos(th), np.sin(th)
    p = frame.points_base
    out = p.copy()
    out[:, 0] = c * p[:, 0] - s * p[:, 1] + x
    out[:, 1] = s * p[:, 0] + c * p[:, 1] + y
    return out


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
        self.wheel = PlanarOdomBuffer(max_extrapolation_s=0.2)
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
        self._prev = (frame.stamp_ns, W_ref)
        self._prev_T = T
        self.stats.seconds += time.perf_counter() - t_start
        return OdometryStep(stamp_ns=frame.stamp_ns, T_odom_base=T, points_base=_voxel(pts, c.points_voxel),
                            T_odom_base_wheel=W_ref, sigma_xyz_yaw=sigma, ok=ok, scan_stamps_ns=frame.scan_stamps_ns)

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
