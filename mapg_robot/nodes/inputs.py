"""Keep-last inputs of the runtime nodes, filled from Zenoh callbacks (thread-safe, light work only).

`LatestPose`: the newest geometry_msgs/PoseStamped of base_link in `map` (x, y, yaw, header
stamp, receipt time); `pose_time_s`: a pose's time on this clock (header stamp or receipt).
`LatestCdr`: the newest sample of a topic as CDR, with a change counter
(the mapping node republishes an unchanged /map every period; consumers rebuild only on change).
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass

from mapg_robot.bus.types import SampleInfo
from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, yaw_of
from mapg_robot.msgs.typestore import deserialize

log = logging.getLogger(__name__)
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"


@dataclass(frozen=True)
class PoseSample:
    """A planar pose in `frame_id`: (x, y m, yaw rad), its header stamp and receipt time (wall ns)."""

    xyyaw: tuple[float, float, float]
    stamp_ns: int
    recv_ns: int


def pose_time_s(stamp_ns: int, recv_ns: int, mode: str, tolerance_s: float) -> tuple[float, str]:
    """(the time of a pose on this process's wall clock (s), the source used: 'header' | 'receipt')."""
    if mode == "header" or (mode == "auto" and abs(recv_ns - stamp_ns) * 1e-9 <= tolerance_s):
        return stamp_ns * 1e-9, "header"
    return recv_ns * 1e-9, "receipt"


class LatestPose:
    """Callback for `bus.subscribe_cdr(topic, POSE_STAMPED, tracker)`: keeps the newest pose in `frame_id`."""

    def __init__(self, frame_id: str = "map"):
        self.frame_id = frame_id
        self._lock = threading.Lock()
        self._latest: PoseSample | None = None
        self.received = self.rejected = 0
        self.last_error: str | None = None

    def __call__(self, cdr: bytes, info: SampleInfo) -> None:
        try:
            msg = deserialize(cdr, POSE_STAMPED)
            if msg.header.frame_id != self.frame_id:
                raise ValueError(f"the pose is in frame '{msg.header.frame_id}', not '{self.frame_id}'")
            T = pose_to_matrix(msg.pose)
        except Exception as exc:  # bad CDR, a zero quaternion, the wrong frame: counted, never used
            self.rejected += 1
            self.last_error = f"a pose was rejected: {exc}"
            return
        sample = PoseSample((float(T[0, 3]), float(T[1, 3]), yaw_of(T)), ns_from_stamp(msg.header.stamp),
                            info.recv_time_ns)
        with self._lock:
            self.received += 1
            self._latest = sample

    @property
    def latest(self) -> PoseSample | None:
        with self._lock:
            return self._latest


class LatestCdr:
    """Callback for `bus.subscribe_cdr(...)`: keeps the newest CDR; `version` counts changed payloads."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._cdr: bytes | None = None
        self.version = 0
        self.recv_ns = 0

    def __call__(self, cdr: bytes, info: SampleInfo) -> None:
        with self._lock:
            self.recv_ns = info.recv_time_ns
            if cdr != self._cdr:
                self._cdr = bytes(cdr)
                self.version += 1

    def get(self) -> tuple[bytes | None, int]:
        """(newest CDR or None, its version)."""
        with self._lock:
            return self._cdr, self.version
