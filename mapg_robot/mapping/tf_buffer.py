"""Sensor extrinsics at a stamp (fixed and joint-driven transforms) and time-interpolated wheel odometry."""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mapg_robot.errors import CalibrationError


def slerp_matrix(R0: np.ndarray, R1: np.ndarray, a: float) -> np.ndarray:
    """R0 * exp(a * log(R0^T R1)): scipy's Slerp between two rotations (the shorter arc), without building
    Rotation objects (~0.9 ms a call: PoseBuffer.at runs for every detection, depth image and step)."""
    R = R0.T @ R1
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * math.sqrt(float(v @ v))  # sin(angle)
    angle = math.atan2(s, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0))
    if s < 1e-12 and angle < 1.0:  # the same orientation
        return R0.copy()
    if angle > math.pi - 1e-6:  # a half turn: the axis is ill-conditioned from the skew part
        return Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([R0, R1])))([a]).as_matrix()[0]
    w = v / (2.0 * s)
    th = a * angle
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return R0 @ (np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K))


class StaticTf:
    """base_link -> sensor frame at a stamp, as tf2 looks it up: fixed edges (/tf_static, the URDF's fixed
    joints) and moving ones (/tf, or /joint_states through the URDF: tf_input.py) interpolated in time;
    a frame with no chain to base_link falls back to calibration/<robot>.yaml's constant extrinsic.

    The name is historical: with `dynamic=False` (mapping.tf.dynamic) it is the old constant-extrinsic
    lookup. With `dynamic=True`, a frame that a moving joint carries (`moving[frame] = joint`, from the
    URDF) never falls back to the constant: a gap in its chain or stale joint states are a
    CalibrationError naming the link, the joint and the stamp."""

    def __init__(self, calibration=None, base_frame: str = "base_link", tolerance_s: float = 0.1,
                 dynamic: bool = True, keep_s: float = 30.0):
        self.base_frame = base_frame
        self._calibration = calibration
        self._edges: dict[str, tuple[str, np.ndarray]] = {}  # child -> (parent, T_parent_child)
        self._moving: dict[str, tuple[str, PoseBuffer]] = {}  # child -> (parent, stamped T_parent_child)
        self.moving: dict[str, str] = {}  # frame -> the URDF joint that moves it (set by tf_input)
        self.dynamic = dynamic
        self.tolerance_ns = int(tolerance_s * 1e9)
        self.keep_ns = int(keep_s * 1e9)

    def add(self, parent: str, child: str, T_parent_child: np.ndarray) -> None:
        self._edges[child] = (parent, np.asarray(T_parent_child, dtype=float))

    def has_static(self, child: str) -> bool:
        return child in self._edges

    def add_moving(self, parent: str, child: str, stamp_ns: int, T_parent_child: np.ndarray) -> None:
        """One stamped transform of a moving edge (/tf, a joint state); older history is trimmed."""
        if child in self._edges:  # a fixed edge wins (a frame on /tf_static and /tf: the static one is the mount)
            return
        entry = self._moving.get(child)
        if entry is None or entry[0] != parent:
            entry = (parent, PoseBuffer(max_extrapolation_s=self.tolerance_ns * 1e-9))
            self._moving[child] = entry
        buf = entry[1]
        buf.add(int(stamp_ns), T_parent_child)
        if len(buf) > 64 and buf._t[0] < stamp_ns - self.keep_ns:
            buf.trim_before(stamp_ns - self.keep_ns)

    def clear_moving(self) -> None:
        """A clock reset: stamped history belongs to the old time base."""
        self._moving.clear()

    def T_base(self, frame: str, stamp_ns: int | None = None) -> np.ndarray:
        """T_base_frame at `stamp_ns` (None: the newest moving transforms); CalibrationError naming the
        frame (and the gap, the joint or the staleness) when there is none."""
        T = np.eye(4)
        f = frame
        seen = set()
        while f != self.base_frame and f not in seen:
            seen.add(f)
            if f in self._edges:
                parent, T_pc = self._edges[f]
            elif self.dynamic and f in self._moving:
                parent, buf = self._moving[f]
                T_pc = buf.at(stamp_ns) if stamp_ns is not None else buf._T[-1]
                if T_pc is None:
                    raise CalibrationError(self._stale(frame, f, parent, buf, stamp_ns))
            else:
                break
            T = T_pc @ T
            f = parent
        if f == self.base_frame:
            return T
        if self.dynamic and f in self.moving:
            joint = self.moving[f]
            raise CalibrationError(f"the TF chain from '{self.base_frame}' to '{frame}' has a gap at '{f}': joint "
                                   f"'{joint}' moves it and no /tf or /joint_states gave its position")
        if self._calibration is not None:
            return self._calibration.T(self.base_frame, frame)
        raise CalibrationError(f"no transform from '{self.base_frame}' to sensor frame '{frame}' in /tf_static or calibration"
                               + (f" (the chain stops at '{f}')" if f != frame else ""))

    def _stale(self, frame: str, f: str, parent: str, buf: PoseBuffer, stamp_ns: int) -> str:
        joint = self.moving.get(f)
        what = f"joint '{joint}' (/joint_states)" if joint else f"'{parent}' -> '{f}' on /tf"
        tol = self.tolerance_ns * 1e-9
        if stamp_ns > buf._t[-1]:
            return (f"the transform of {what} is {(stamp_ns - buf._t[-1]) * 1e-9:.2f} s older than the "
                    f"'{frame}' message at {stamp_ns * 1e-9:.3f} s (tf_tolerance {tol:.2f} s): stale joint states")
        return (f"the '{frame}' message at {stamp_ns * 1e-9:.3f} s is {(buf._t[0] - stamp_ns) * 1e-9:.2f} s before "
                f"the first transform of {what} (tf_tolerance {tol:.2f} s)")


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
        T[:3, :3] = slerp_matrix(T0[:3, :3], T1[:3, :3], a)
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
