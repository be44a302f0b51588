"""A pose for every front-end step (every scan), not only for the keyframes.

Each step is stored relative to the odometry frame (T_odom_base, SE(2)) with the index of the
newest keyframe at or before it. Its map pose is the front end's relative motion applied to the
optimised keyframes around it: the map <- odom correction C = T_map_kf @ inv(T_odom_kf) of the
keyframe before and of the one after are blended by time (SE(2): translation and yaw linearly), so
the trajectory is continuous across keyframes and follows every re-optimisation:

    rec = StepRecorder()
    rec.add(stamp_ns, T_odom_base, keyframe_index)     # after PoseGraph2D.add_step
    rows = rec.tum(keyframes)                          # (N, 8) TUM rows t x y z qx qy qz qw

Steps recorded before a keyframe exists (a resumed session still relocalising) are never added.
Rows come out sorted by stamp, one per stamp (the first recorded).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class StepRecorder:
    def __init__(self) -> None:
        self._stamp: list[int] = []
        self._kf: list[int] = []
        self._xyt: list[tuple[float, float, float]] = []

    def __len__(self) -> int:
        return len(self._stamp)

    def add(self, stamp_ns: int, T_odom_base: np.ndarray, keyframe_index: int) -> None:
        self._stamp.append(int(stamp_ns))
        self._kf.append(int(keyframe_index))
        self._xyt.append((float(T_odom_base[0, 3]), float(T_odom_base[1, 3]),
                          math.atan2(T_odom_base[1, 0], T_odom_base[0, 0])))

    def poses(self, keyframes: Sequence) -> tuple[np.ndarray, np.ndarray]:
        """(stamps_ns (N,), x y yaw (N, 3)) in the map frame, from the keyframes' current poses."""
        if not self._stamp:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
        stamp, first = np.unique(np.asarray(self._stamp, dtype=np.int64), return_index=True)  # sorted, one per stamp
        kf = np.asarray(self._kf, dtype=np.int64)[first]
        odom = np.asarray(self._xyt, dtype=float)[first]
        # per keyframe: the correction map <- odom as (x, y, yaw) and its stamp
        corr = np.array([_se2(k.T_map_base @ np.linalg.inv(k.T_odom_base)) for k in keyframes]).reshape(-1, 3)
        kf_t = np.array([k.stamp_ns for k in keyframes], dtype=np.int64)
        nxt = np.minimum(kf + 1, len(keyframes) - 1)
        span = (kf_t[nxt] - kf_t[kf]).astype(float)
        # a session boundary (the next keyframe is a new odom frame) or the last keyframe: no blending
        same = (nxt != kf) & (span > 0) & (kf_t[nxt] >= stamp)
        a = np.where(same, np.clip((stamp - kf_t[kf]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)
        c0, c1 = corr[kf], corr[nxt]
        dyaw = (c1[:, 2] - c0[:, 2] + math.pi) % (2 * math.pi) - math.pi
        c = np.column_stack([c0[:, 0] + a * (c1[:, 0] - c0[:, 0]), c0[:, 1] + a * (c1[:, 1] - c0[:, 1]), c0[:, 2] + a * dyaw])
        cs, sn = np.cos(c[:, 2]), np.sin(c[:, 2])
        x = c[:, 0] + cs * odom[:, 0] - sn * odom[:, 1]
        y = c[:, 1] + sn * odom[:, 0] + cs * odom[:, 1]
        yaw = (c[:, 2] + odom[:, 2] + math.pi) % (2 * math.pi) - math.pi
        return stamp, np.column_stack([x, y, yaw])

    def tum(self, keyframes: Sequence) -> np.ndarray:
        stamp, xyt = self.poses(keyframes)
        return tum_rows(stamp, xyt)


def tum_rows(stamps_ns: np.ndarray, xyt: np.ndarray) -> np.ndarray:
    """(N, 8) TUM rows of planar poses (z = 0, quaternion about +z)."""
    rows = np.zeros((len(stamps_ns), 8))
    rows[:, 0] = np.asarray(stamps_ns, dtype=np.int64) * 1e-9
    rows[:, 1:3] = xyt[:, :2]
    rows[:, 6] = np.sin(xyt[:, 2] / 2)
    rows[:, 7] = np.cos(xyt[:, 2] / 2)
    return rows


def _se2(T: np.ndarray) -> tuple[float, float, float]:
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])
