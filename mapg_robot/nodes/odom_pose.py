"""The control node's own pose of base_link in `map`: the newest wheel /odom composed with map -> odom.

    src = OdomMapPose("map", "odom", max_tf_age_s=2.0)
    bus.subscribe_cdr("/odom", ODOMETRY, src.on_odom)
    bus.subscribe_cdr("/tf", TF_MESSAGE, src.on_tf)
    src.latest      # PoseSample(T_map_odom * T_odom_base, the /odom stamp, its receipt) or None

This is REP-105's chain as Nav2's controller reads it from TF: the base's odometry is fresh at its
own rate, straight from the robot's driver; the localisation's correction map -> odom changes
slowly and may be seconds old. The mapping node publishes the same product on `/mapg/pose`, but
from its own process: a mapping process starved of CPU delivered that pose 0.6 s late and the
follower stopped for stale localisation, although the wheels' odometry was on time. Here the
pose is as old as the newest /odom. The correction is used while a map -> odom arrived within
`max_tf_age_s` of wall time (the mapping node still publishes it); after that there is no pose
from this source and the follower's staleness rule stops the base as before.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from mapg_robot.bus.types import SampleInfo
from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.nodes.inputs import PoseSample

ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"


class OdomMapPose:
    """Callbacks `on_odom` / `on_tf` (light work, any thread) and `latest` (see the module docstring)."""

    def __init__(self, map_frame: str, odom_frame: str, max_tf_age_s: float):
        self.map_frame, self.odom_frame, self.max_tf_age_s = map_frame, odom_frame, max_tf_age_s
        self._lock = threading.Lock()
        self._T_map_odom: np.ndarray | None = None
        self._tf_recv_s = 0.0  # monotonic receipt of the newest map -> odom
        self._odom: tuple[float, float, float, int, int] | None = None  # x, y, yaw in odom, stamp, recv ns
        self.rejected = 0

    def on_tf(self, cdr: bytes, _info: SampleInfo) -> None:
        try:
            msg = deserialize(cdr, TF_MESSAGE)
        except Exception:  # a bad sample is counted, never used
            self.rejected += 1
            return
        for tf in msg.transforms:
            if tf.header.frame_id.lstrip("/") == self.map_frame and tf.child_frame_id.lstrip("/") == self.odom_frame:
                T = transform_to_matrix(tf.transform)
                with self._lock:
                    self._T_map_odom, self._tf_recv_s = T, time.monotonic()

    def on_odom(self, cdr: bytes, info: SampleInfo) -> None:
        try:
            msg = deserialize(cdr, ODOMETRY)
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
            if not all(math.isfinite(v) for v in (p.x, p.y, yaw)):
                raise ValueError("a non-finite odometry pose")
        except Exception:
            self.rejected += 1
            return
        with self._lock:
            self._odom = (float(p.x), float(p.y), yaw, ns_from_stamp(msg.header.stamp), info.recv_time_ns)

    @property
    def latest(self) -> PoseSample | None:
        with self._lock:
            T, odom, tf_recv = self._T_map_odom, self._odom, self._tf_recv_s
        if T is None or odom is None or time.monotonic() - tf_recv > self.max_tf_age_s:
            return None
        x, y, yaw, stamp_ns, recv_ns = odom
        c, s = float(T[0, 0]), float(T[1, 0])
        return PoseSample((c * x - s * y + float(T[0, 3]), s * x + c * y + float(T[1, 3]),
                           math.remainder(yaw + math.atan2(s, c), 2 * math.pi)), stamp_ns, recv_ns)


class ControlPose:
    """The pose the follower uses: the newer of the mapping node's `/mapg/pose` (call this object with
    its samples, as a LatestPose) and `odom` (an OdomMapPose, or None for /mapg/pose only). On equal
    stamps the odometry chain wins, so a steady stream keeps one source."""

    def __init__(self, frame_id: str, odom: OdomMapPose | None):
        from mapg_robot.nodes.inputs import LatestPose

        self.mapped, self.odom = LatestPose(frame_id), odom
        self.source = "none"  # which one `latest` gave last: "odom+tf" | "mapping" | "none"

    def __call__(self, cdr: bytes, info: SampleInfo) -> None:
        self.mapped(cdr, info)

    @property
    def latest(self) -> PoseSample | None:
        a = self.odom.latest if self.odom is not None else None
        b = self.mapped.latest
        if a is not None and (b is None or a.stamp_ns >= b.stamp_ns):
            self.source = "odom+tf"
            return a
        self.source = "mapping" if b is not None else "none"
        return b
