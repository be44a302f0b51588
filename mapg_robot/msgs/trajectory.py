"""numpy <-> nav_msgs/Path and trajectory_msgs/MultiDOFJointTrajectory for a planar base.

Poses are (x, y, yaw) rows in the header frame (normally `map`). In the MultiDOF message
the single joint (default "base") carries, per point, the transform map -> base_link, the
velocity and the acceleration, both expressed in the header frame (linear x, y in m/s and
m/s^2, angular z in rad/s and rad/s^2), and `time_from_start` relative to the header stamp.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import (header, ns_from_stamp, se2_matrix, transform_msg, transform_to_matrix,
                                      vector3, yaw_of)
from mapg_robot.msgs.nav import path_msg
from mapg_robot.msgs.typestore import msg_class


def checked_poses(a: Any, what: str) -> np.ndarray:
    """(N, 3) float64 x, y, yaw of `a`, or MapgError naming `what`."""
    p = np.asarray(a, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise MapgError(f"{what} must be an (N, 3) array of x, y, yaw, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise MapgError(f"{what} contains NaN or infinite values")
    return p


def checked_samples(t_s: Any, poses_xyyaw: Any, vel: Any, acc: Any) -> tuple[np.ndarray, ...]:
    """(t (M,), poses, vel, acc (M, 3)) of a sampled trajectory, or MapgError: same lengths, finite,
    times non-negative and strictly increasing."""
    t = np.asarray(t_s, dtype=np.float64).reshape(-1)
    p = checked_poses(poses_xyyaw, "trajectory poses")
    v, a = checked_poses(vel, "trajectory velocities"), checked_poses(acc, "trajectory accelerations")
    if not (len(t) == len(p) == len(v) == len(a)):
        raise MapgError("trajectory times, poses, velocities and accelerations must have the same length")
    if not np.all(np.isfinite(t)) or np.any(t < 0) or np.any(np.diff(t) <= 0):
        raise MapgError("trajectory times must be finite, non-negative and strictly increasing")
    return t, p, v, a


def path_msg_from_xyyaw(path_xyyaw: np.ndarray, t_ns: int, frame_id: str = "map") -> Any:
    """nav_msgs/Path of a planar path (N, 3) x, y, yaw; every pose carries the same stamp."""
    p = checked_poses(path_xyyaw, "a path")
    return path_msg([se2_matrix(x, y, yaw) for x, y, yaw in p], t_ns, frame_id)


def multidof_trajectory_msg(t_s: np.ndarray, poses_xyyaw: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                            t_ns: int, frame_id: str = "map", joint_name: str = "base") -> Any:
    """trajectory_msgs/MultiDOFJointTrajectory from samples: t (M,) s from the start, poses/vel/acc (M, 3)."""
    t, p, v, a = checked_samples(t_s, poses_xyyaw, vel, acc)
    Twist = msg_class("geometry_msgs/msg/Twist")
    Point = msg_class("trajectory_msgs/msg/MultiDOFJointTrajectoryPoint")
    Duration = msg_class("builtin_interfaces/msg/Duration")

    def twist(r: np.ndarray) -> Any:
        return Twist(linear=vector3((r[0], r[1], 0.0)), angular=vector3((0.0, 0.0, r[2])))

    points = []
    for ti, pi, vi, ai in zip(t, p, v, a):
        ns = int(round(ti * 1e9))
        points.append(Point(transforms=[transform_msg(se2_matrix(*pi))], velocities=[twist(vi)],
                            accelerations=[twist(ai)],
                            time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    return msg_class("trajectory_msgs/msg/MultiDOFJointTrajectory")(
        header=header(t_ns, frame_id), joint_names=[joint_name], points=points)


def multidof_trajectory_to_arrays(msg: Any, joint_name: str = "base") -> tuple[np.ndarray, ...]:
    """(t (M,) s from the start, poses (M, 3) with yaw unwrapped, vel (M, 3), acc (M, 3)) of one joint."""
    if joint_name not in msg.joint_names:
        raise MapgError(f"the trajectory has no joint '{joint_name}' (joints: {', '.join(msg.joint_names) or 'none'})")
    j = list(msg.joint_names).index(joint_name)
    t, poses, vel, acc = [], [], [], []
    for pt in msg.points:
        if len(pt.transforms) <= j:
            raise MapgError("a trajectory point has fewer transforms than joint names")
        T = transform_to_matrix(pt.transforms[j])
        t.append(ns_from_stamp(pt.time_from_start) * 1e-9)
        poses.append((T[0, 3], T[1, 3], yaw_of(T)))
        for out, tw in ((vel, pt.velocities), (acc, pt.accelerations)):
            out.append((tw[j].linear.x, tw[j].linear.y, tw[j].angular.z) if len(tw) > j else (0.0, 0.0, 0.0))
    poses_a = np.array(poses, dtype=np.float64).reshape(-1, 3)
    poses_a[:, 2] = np.unwrap(poses_a[:, 2])
    return (np.array(t), poses_a, np.array(vel, dtype=np.float64).reshape(-1, 3),
            np.array(acc, dtype=np.float64).reshape(-1, 3))


def trajectory_msgs_of(traj: Any, hz: float, t_ns: int, frame_id: str = "map", joint_name: str = "base"):
    """(nav_msgs/Path of the input path, MultiDOFJointTrajectory sampled at hz) of a motion.trajectory.Trajectory."""
    t, pose, vel, acc = traj.sample_grid(hz)
    return (path_msg_from_xyyaw(traj.path_map, t_ns, frame_id),
            multidof_trajectory_msg(t, pose, vel, acc, t_ns, frame_id, joint_name))


class SampledTrajectory:
    """A trajectory rebuilt from samples (e.g. a received MultiDOFJointTrajectory), for the follower.

    Poses are cubic Hermite splines through the sampled poses and velocities (C1, exact at
    the samples); velocity and acceleration are interpolated linearly. With ruckig's 10 Hz
    samples of a jerk-limited motion the pose error between samples is well below 1 mm.
    """

    def __init__(self, t_s: np.ndarray, poses_xyyaw: np.ndarray, vel: np.ndarray, acc: np.ndarray):
        self.t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        self.pose, self.vel, self.acc = (checked_poses(x, "trajectory samples") for x in (poses_xyyaw, vel, acc))
        if len(self.t) == 0 or not (len(self.t) == len(self.pose) == len(self.vel) == len(self.acc)):
            raise MapgError("a sampled trajectory needs as many times as poses, velocities and accelerations (>= 1)")
        if np.any(np.diff(self.t) <= 0):
            raise MapgError("trajectory times must be strictly increasing")
        self.pose = self.pose.copy()
        self.pose[:, 2] = np.unwrap(self.pose[:, 2])
        self.duration = float(self.t[-1] - self.t[0])

    @classmethod
    def from_msg(cls, msg: Any, joint_name: str = "base") -> "SampledTrajectory":
        return cls(*multidof_trajectory_to_arrays(msg, joint_name))

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose (3,), vel (3,), acc (3,)) in the header frame at t seconds from the first sample (clipped)."""
        t = self.t[0] + min(max(float(t_s), 0.0), self.duration)
        k = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, max(len(self.t) - 2, 0)))
        if len(self.t) == 1:
            return self.pose[0].copy(), self.vel[0].copy(), self.acc[0].copy()
        h = self.t[k + 1] - self.t[k]
        u = (t - self.t[k]) / h
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        pose = h00 * self.pose[k] + h10 * h * self.vel[k] + h01 * self.pose[k + 1] + h11 * h * self.vel[k + 1]
        lerp = lambda x: (1 - u) * x[k] + u * x[k + 1]  # noqa: E731
        return pose, lerp(self.vel), lerp(self.acc)
