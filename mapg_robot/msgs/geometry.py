"""Header, stamp, pose and transform converters between ROS 2 messages and 4x4 matrices."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import msg_class


class QuaternionError(MapgError, ValueError):
    """A zero or non-finite quaternion (a ValueError too, for existing callers)."""


def stamp_from_ns(t_ns: int) -> Any:
    """builtin_interfaces/Time from integer nanoseconds."""
    Time = msg_class("builtin_interfaces/msg/Time")
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def ns_from_stamp(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header(t_ns: int, frame_id: str) -> Any:
    return msg_class("std_msgs/msg/Header")(stamp=stamp_from_ns(t_ns), frame_id=frame_id)


def vector3(v: np.ndarray) -> Any:
    return msg_class("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """(4,) quaternion x, y, z, w (w >= 0) of a 3x3 rotation matrix.

    Closed form (Shepperd: the largest of w, x, y, z first, so it stays accurate near 180 deg);
    ~10x faster than scipy's Rotation per call, which matters at 50-100 poses per message."""
    m = np.asarray(R, dtype=float)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > max(m[0, 0], m[1, 1], m[2, 2]):
        r = np.sqrt(1.0 + t) * 2.0
        q = np.array([(m[2, 1] - m[1, 2]) / r, (m[0, 2] - m[2, 0]) / r, (m[1, 0] - m[0, 1]) / r, 0.25 * r])
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        r = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        q = np.array([0.25 * r, (m[0, 1] + m[1, 0]) / r, (m[0, 2] + m[2, 0]) / r, (m[2, 1] - m[1, 2]) / r])
    elif m[1, 1] >= m[2, 2]:
        r = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        q = np.array([(m[0, 1] + m[1, 0]) / r, 0.25 * r, (m[1, 2] + m[2, 1]) / r, (m[0, 2] - m[2, 0]) / r])
    else:
        r = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        q = np.array([(m[0, 2] + m[2, 0]) / r, (m[1, 2] + m[2, 1]) / r, 0.25 * r, (m[1, 0] - m[0, 1]) / r])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def pose_msg(T: np.ndarray) -> Any:
    """geometry_msgs/Pose from a 4x4 homogeneous transform."""
    Pose = msg_class("geometry_msgs/msg/Pose")
    Point = msg_class("geometry_msgs/msg/Point")
    Quaternion = msg_class("geometry_msgs/msg/Quaternion")
    q = quaternion_xyzw(T[:3, :3])
    return Pose(
        position=Point(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def matrix_from_xyz_quat(xyz: Any, q_xyzw: Any) -> np.ndarray:
    """4x4 transform of a translation and a quaternion x, y, z, w (normalised here).

    In plain floats, the arithmetic of scipy's Rotation.from_quat(q / |q|).as_matrix() (it
    normalises once more) step for step, so the same bits at ~1/7 of the cost: odometry, tf and
    detections come through here at 30-100 Hz."""
    try:
        x, y, z, w = (float(v) for v in q_xyzw)
    except (TypeError, ValueError):
        raise ValueError(f"a quaternion has 4 numbers x, y, z, w, got {q_xyzw!r}") from None
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)) or not 1e-9 <= n < math.inf:
        raise QuaternionError(f"quaternion {[x, y, z, w]} is zero or not finite")
    for _ in range(2):  # q / |q|, then Rotation.from_quat's own normalisation
        x, y, z, w = x / n, y / n, z / n, w / n
        n = math.sqrt(x * x + y * y + z * z + w * w)
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    px, py, pz = (float(v) for v in xyz)
    return np.array([[x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw), px],
                     [2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw), py],
                     [2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2, pz],
                     [0.0, 0.0, 0.0, 1.0]])


def pose_to_matrix(pose: Any) -> np.ndarray:
    p, q = pose.position, pose.orientation
    return matrix_from_xyz_quat((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def transform_msg(T: np.ndarray) -> Any:
    Transform = msg_class("geometry_msgs/msg/Transform")
    Quaternion = msg_class("geometry_msgs/msg/Quaternion")
    q = quaternion_xyzw(T[:3, :3])
    return Transform(
        translation=vector3(T[:3, 3]),
        rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def transform_to_matrix(tf: Any) -> np.ndarray:
    t, q = tf.translation, tf.rotation
    return matrix_from_xyz_quat((t.x, t.y, t.z), (q.x, q.y, q.z, q.w))


def se2_matrix(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """4x4 transform of a planar pose."""
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


def yaw_of(T: np.ndarray) -> float:
    return float(np.arctan2(T[1, 0], T[0, 0]))
