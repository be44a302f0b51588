"""Static transforms and time-interpolated wheel odometry, as a mapping stage needs them."""

from __future__ import annotations

import bisect

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mapg_robot.errors import CalibrationError


class StaticTf:
    """base_link -> sensor extrinsics: from /tf_static when the log has them, else calibration."""

    def __init__(self, calibration=None, base_frame: str = "base_link"):
        self.base_frame = base_frame
        self._calibration = calibration
        self._edges: dict[str, tuple[str, np.ndarray]] = {}  # child -> (parent, T_parent_child)

    def add(self, parent: str, child: str, T_parent_child: np.ndarray) -> None:
        self._edges[child] = (parent, np.asarray(T_parent_child, dtype=float))

    def T_base(self, frame: str) -> np.ndarray:
        """T_base_frame; raises CalibrationError naming the frame when it is unknown."""
        T = np.eye(4)
        f = frame
        seen = set()
        while f != self.base_frame and f in self._edges and f not in seen:
            seen.add(f)
            parent, T_pc = self._edges[f]
            T = T_pc @ T
            f = parent
        if f == self.base_frame:
            return T
        if self._calibration is not None:
            return self._calibration.T(self.base_frame, frame)
        raise CalibrationError(f"no transform from '{self.base_frame}' to sensor frame '{frame}' in /tf_static or calibration")


class PoseBuffer:
    """Stamped poses (e.g. odom -> base_link from /odom) with interpolation in time."""

    def __init__(self, max_extrapolation_s: float = 0.2):
        self._t: list[int] = []
        self._T: list[np.ndarray] = []
        self.max_extrapolation_ns = int(max_extrapolation_s * 1e9)
        self.dropped_out_of_order = 0

    def __len__(self) -> int:
        return len(self._t)

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the newest pose, or None while empty."""
        return self._t[-1] if self._t else None

    def add(self, stamp_ns: int, T: np.ndarray) -> None:
        if self._t and stamp_ns <= self._t[-1]:
            self.dropped_out_of_order += 1
            return
        self._t.append(int(stamp_ns))
        self._T.append(np.asarray(T, dtype=float))

    def at(self, stamp_ns: int) -> np.ndarray | None:
        """The pose at `stamp_ns` (SLERP + linear), or None outside the buffer (+ tolerance)."""
        if not self._t:
            return None
        k = bisect.bisect_left(self._t, stamp_ns)
        if k < len(self._t) and self._t[k] == stamp_ns:
            return self._T[k]
        if k == 0:
            return self._T[0] if self._t[0] - stamp_ns <= self.max_extrapolation_ns else None
        if k == len(self._t):
            return self._T[-1] if stamp_ns - self._t[-1] <= self.max_extrapolation_ns else None
        t0, t1 = self._t[k - 1], self._t[k]
        a = (stamp_ns - t0) / (t1 - t0)
        T0, T1 = self._T[k - 1], self._T[k]
        T = np.eye(4)
        rots = Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]]))
        T[:3, :3] = Slerp([0.0, 1.0], rots)([a]).as_matrix()[0]
        T[:3, 3] = (1 - a) * T0[:3, 3] + a * T1[:3, 3]
        return T

    def clear(self) -> None:
        """Forget every pose (a clock reset: the next stamps start a new time base)."""
        self._t.clear()
        self._T.clear()

    def trim_before(self, stamp_ns: int) -> None:
        """Forget poses older than `stamp_ns` (keeps one before it for interpolation)."""
        k = max(0, bisect.bisect_left(self._t, stamp_ns) - 1)
        del self._t[:k]
        del self._T[:k]
