"""2D planar scans of several lidars -> one base_link SensorFrame per sweep (the 2D front end's input).

    merger = ScanMerger(["/scan_left", "/scan_right"], static_tf, tolerance_s=0.05, stats=ScanStats())
    frames = merger.add(topic, laser_scan_msg)   # SensorFrames that became complete
    frames += merger.flush()                     # the pending scans, without their partners

`ScanMerger` pairs the configured LaserScan topics (the AI Worker's left/right lidars arrive half
a period apart) greedily in arrival order: a scan joins the pending scans of the other topics when
all stamps lie within `pair_tolerance` (default half a period); a second scan of the same topic,
or a partner too far away, flushes the pending ones alone (`singles`). Each beam i is stamped
`stamp + i * time_increment` (`scan_to_base`); NaN/inf and out-of-range beams, empty scans,
out-of-order and duplicated stamps are dropped and counted in `ScanStats` (the 2D front end's
counts, scan2d.Scan2DFrontEnd keeps the rest of them). The frame's reference time
(`SensorFrame.stamp_ns`) is its LATEST beam, the time KISS-ICP's own deskew refers to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.mapping.scan_guard import ScanGuard
from mapg_robot.mapping.tf_buffer import StaticTf
from mapg_robot.mapping.types import SensorFrame
from mapg_robot.msgs.geometry import ns_from_stamp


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
    prior_searches: int = 0  # motion priors whose turn the calibrated wheels could not vouch for, searched (gap_search.py)
    prior_corrections: int = 0  # ... of them replaced by a clear correlative match
    wheel_model: dict[str, float] = field(default_factory=dict)  # the /odom error model (wheel_calibration.py)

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
