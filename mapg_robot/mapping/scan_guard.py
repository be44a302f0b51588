"""What the 2D front end could not use of its input, per topic, in words (design §9: counted, never silent).

`Scan2DFrontEnd` tells the guard about every scan it took (`scan`) and every scan it skipped because
its frame has no transform to the base (`unknown_frame`); `notes()` are the sentences `mapg map`
prints and writes into summary.json, `unusable()` the one sentence when nothing could be
registered at all (instead of a map built from wheel odometry alone):

    guard.notes(stats)      # ["20 of 81 scans on /scan had no valid range (all inf/NaN) ...", ...]
    guard.unusable(stats)   # "all 120 scans on /scan have no valid ranges (all inf/NaN): ..." or None

`planar_odom_pose` reads a nav_msgs/Odometry, refusing (BadOdom, counted) a NaN pose or a zero quaternion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class BadOdom(Exception):
    """A nav_msgs/Odometry with a NaN position or a zero quaternion (counted as ScanStats.bad_odom)."""


def planar_odom_pose(msg: Any) -> np.ndarray:
    """Planar T_odom_base of a nav_msgs/Odometry (yaw from the quaternion; roll/pitch dropped); BadOdom if unusable."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    n = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w
    if not (n > 1e-12 and math.isfinite(n) and math.isfinite(p.x) and math.isfinite(p.y)):
        raise BadOdom()
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    T[0, 3], T[1, 3] = p.x, p.y
    return T


@dataclass
class _Topic:
    scans: int = 0
    empty: int = 0  # no beam inside [range_min, range_max]
    empty_finite: int = 0  # ... of which some beams were finite (out of range, not inf/NaN)
    runs: int = 0  # stretches of consecutive empty scans
    run_start_ns: int | None = None  # the current stretch
    run_last_ns: int | None = None
    longest: tuple[float, int, int] = (-1.0, 0, 0)  # (seconds, first stamp, scans) of the longest stretch
    run_n: int = 0
    first_ns: int | None = None
    unknown: dict[str, int] = field(default_factory=dict)  # frame -> scans skipped


class ScanGuard:
    def __init__(self, topics: list[str], base_frame: str = "base_link", min_points: int = 40):
        self.base_frame, self.min_points = base_frame, min_points
        self.topics: dict[str, _Topic] = {t: _Topic() for t in topics}

    def scan(self, topic: str, stamp_ns: int, valid_beams: int, msg: Any) -> None:
        """One scan taken by the merger (after the stamp-order checks) with `valid_beams` usable returns."""
        s = self.topics.setdefault(topic, _Topic())
        s.scans += 1
        s.first_ns = stamp_ns if s.first_ns is None else s.first_ns
        if valid_beams > 0:
            self._end_run(s)
            return
        s.empty += 1
        s.empty_finite += bool(np.isfinite(np.asarray(msg.ranges, dtype=np.float64)).any())
        if s.run_start_ns is None:
            s.runs += 1
            s.run_start_ns, s.run_n = stamp_ns, 0
        s.run_last_ns = stamp_ns
        s.run_n += 1

    def unknown_frame(self, topic: str, frame_id: str) -> None:
        s = self.topics.setdefault(topic, _Topic())
        s.unknown[frame_id] = s.unknown.get(frame_id, 0) + 1
        self._end_run(s)

    @staticmethod
    def _current(s: _Topic) -> tuple[float, int, int]:
        """The longest stretch so far, the one still going included."""
        if s.run_start_ns is None:
            return s.longest
        now = ((s.run_last_ns - s.run_start_ns) * 1e-9, s.run_start_ns, s.run_n)
        return now if now[0] > s.longest[0] else s.longest

    def _end_run(self, s: _Topic) -> None:
        s.longest = self._current(s)
        s.run_start_ns = s.run_last_ns = None

    def _why(self, s: _Topic) -> str:
        return "all inf/NaN" if s.empty_finite == 0 else (
            "inf/NaN or outside [range_min, range_max]" if s.empty_finite < s.empty else "outside [range_min, range_max]")

    def notes(self, stats: Any) -> list[str]:
        """Sentences on the scans that were skipped or carried no range, and on dropped stamps."""
        out = []
        for topic, s in self.topics.items():
            wheel = "; their frames were dead-reckoned on the wheel odometry" if stats.no_wheel == 0 else ""
            if s.empty and s.empty == s.scans:
                out.append(f"all {s.scans} scans on {topic} had no valid range ({self._why(s)}){wheel}")
            elif s.empty:
                d, t0, n = self._current(s)
                a = (t0 - s.first_ns) * 1e-9
                out.append(f"{s.empty} of {s.scans} scans on {topic} had no valid range ({self._why(s)}) in "
                           f"{s.runs} stretch{'es' if s.runs > 1 else ''}, the longest {n} scans from {a:.1f} s to "
                           f"{a + d:.1f} s after its first scan{wheel}")
            for frame, n in s.unknown.items():
                out.append(f"{n} scans on {topic} were skipped: their frame '{frame}' had no transform to "
                           f"'{self.base_frame}' (in /tf_static or the calibration) when they came")
        late = [f"{n} {what}" for n, what in ((stats.out_of_order, "with a stamp before the previous one on their topic"),
                                              (stats.duplicates, "with a duplicated stamp")) if n]
        if late:
            out.append(f"scans dropped: {' and '.join(late)}")
        odom = [f"{n} {what}" for n, what in ((stats.odom_out_of_order, "out of stamp order"),
                                              (stats.bad_odom, "with a NaN pose or a zero quaternion")) if n]
        if odom:
            out.append(f"wheel-odometry messages dropped: {' and '.join(odom)}")
        m = stats.wheel_model
        terms = [f"{what} {m[k]:+.{p}f}{unit}" for k, what, unit, p in (
            ("yaw_bias_deg_s", "yaw rate bias", " deg/s", 3), ("yaw_scale", "turn scale", "", 4),
            ("yaw_per_m_deg", "yaw per metre", " deg/m", 3), ("distance_scale", "distance scale", "", 4)) if m.get(k)]
        if terms:
            how = ("corrected against the scans as it went" if m.get("applied", True)
                   else "estimated against the scans but not corrected (wheel_calibration is off)")
            out.append(f"the wheel odometry has systematic errors, {how} "
                       f"(mapping.odom.scan2d.wheel_calibration; at the end: {', '.join(terms)})")
        if stats.prior_searches:
            out.append(f"{stats.prior_searches} motion priors (across gaps in the scans) had a turn the calibrated wheels "
                       f"could not vouch for and were searched against the local map (mapping.odom.scan2d."
                       f"prior_search); {stats.prior_corrections} of them were replaced by a clear scan match")
        return out

    def unusable(self, stats: Any) -> str | None:
        """The one sentence when the front end registered no scan at all (None otherwise)."""
        if stats.registered > 0:
            return None
        seen = {t: s for t, s in self.topics.items() if s.scans or s.unknown}
        if not seen:
            return None  # no scan at all: the mapper's "no keyframes" sentence
        empty = [t for t, s in seen.items() if s.scans and s.empty == s.scans]
        unknown = [t for t, s in seen.items() if not s.scans and s.unknown]
        if len(empty) == len(seen):
            parts = [f"all {seen[t].scans} scans on {t}" for t in empty]
            why = self._why(seen[empty[0]])
            return f"{' and '.join(parts)} have no valid ranges ({why}): there is nothing to map"
        if len(unknown) == len(seen):
            parts = [f"all {sum(seen[t].unknown.values())} scans on {t} are in frame "
                     f"{', '.join(repr(f) for f in seen[t].unknown)}" for t in unknown]
            return f"{' and '.join(parts)}, with no transform to '{self.base_frame}' in /tf_static or the calibration"
        parts, why = [], []
        for t, s in seen.items():
            skipped = sum(s.unknown.values())
            parts.append(f"{s.scans + skipped} scans on {t}")
            why += ([f"{s.empty} on {t} without a valid range"] if s.empty else []) + \
                   ([f"{skipped} on {t} in a frame with no transform to '{self.base_frame}'"] if skipped else [])
        if stats.too_few_points:
            why.append(f"{stats.too_few_points} frames with fewer than {self.min_points} valid points "
                       "(mapping.odom.scan2d.min_points)")
        return f"none of the {' and '.join(parts)} could be registered: {', '.join(why)}"
