"""The planner node's outgoing path and trajectory as CDR bytes, written straight from numpy.

`trajectory_cdr(traj, hz, t_ns, frame)` returns the nav_msgs/Path and the MultiDOFJointTrajectory
that `msgs.trajectory.trajectory_msgs_of` builds, serialised: byte for byte what rosbags' CDR
serialiser makes of those messages (tests/test_node_trajectory_cdr.py), without making them. Building
~200 trajectory points and ~160 path poses as rosbags objects and serialising them took 13 ms on an
idle box and 20-35 ms in the live runtime, and its ~10,000 short-lived objects per command set off
the garbage collector's collections inside the command's path; here it is one numpy record array
per message.

Layout (little-endian plain CDR, 4-byte encapsulation header 00 01 00 00; every field aligned to its
size from the end of that header): a trajectory point whose first byte is 8-aligned is a fixed
184-byte record (transforms[1], velocities[1], accelerations[1], time_from_start); the first
point may start 4 bytes off, and is then 180 bytes long (no pad before its transform).
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from mapg_robot.msgs.trajectory import checked_poses, checked_samples

_HEADER = b"\x00\x01\x00\x00"


def _point_dtype(first_pad: bool) -> np.dtype:
    """A MultiDOFJointTrajectoryPoint with one joint; `first_pad`: the point starts 8-aligned (a pad
    word after the transforms count), else it starts 4 bytes past an 8 boundary."""
    p = 4 if first_pad else 0
    return np.dtype({"names": ["n_tf", "tf", "n_vel", "vel", "n_acc", "acc", "sec", "nsec"],
                     "formats": ["<u4", ("<f8", 7), "<u4", ("<f8", 6), "<u4", ("<f8", 6), "<i4", "<u4"],
                     "offsets": [0, 4 + p, 60 + p, 68 + p, 116 + p, 124 + p, 172 + p, 176 + p],
                     "itemsize": 180 + p})


def _pose_dtype(frame_len: int, first_offset: int) -> tuple[np.dtype, int]:
    """A PoseStamped (stamp, frame_id, Pose) whose first byte lies at `first_offset` (4-aligned), and the
    4-aligned offset the next one starts at."""
    o = first_offset + 8  # stamp
    o += 4  # frame length
    o_frame = o
    o += frame_len  # characters + NUL
    o_pose = (o + 7) // 8 * 8
    end = o_pose + 56
    return np.dtype({"names": ["sec", "nsec", "n_frame", "frame", "pose"],
                     "formats": ["<i4", "<u4", "<u4", ("S", frame_len), ("<f8", 7)],
                     "offsets": [0, 4, 8, o_frame - first_offset, o_pose - first_offset],
                     "itemsize": end - first_offset}), end


def _string(s: bytes, offset: int) -> tuple[bytes, int]:
    """A CDR string (length with NUL, characters, NUL) at 4-aligned `offset`, padded to 4; its bytes and end."""
    raw = struct.pack("<I", len(s) + 1) + s + b"\x00"
    pad = -(offset + len(raw)) % 4
    return raw + b"\x00" * pad, offset + len(raw) + pad


def _stamp(t_ns: int) -> bytes:
    return struct.pack("<iI", int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000))


def planar_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(N, 4) x, y, z, w of rotations by `yaw` about z, as `msgs.geometry.quaternion_xyzw` computes them
    from the rotation matrix (same branches and operations, so the same bits)."""
    c, s = np.cos(yaw), np.sin(yaw)
    t = (c + c) + 1.0
    first = t > np.maximum(c, 1.0)
    r = np.where(first, np.sqrt(1.0 + t) * 2.0, np.sqrt(((1.0 + 1.0) - c) - c) * 2.0)
    z = np.where(first, (s - -s) / r, 0.25 * r)
    w = np.where(first, 0.25 * r, (s - -s) / r)
    n = np.sqrt(z * z + w * w)
    z, w = z / n, w / n
    flip = w < 0  # quaternion_xyzw returns -q then: its zero x and y become -0.0
    q = np.empty((len(yaw), 4))
    q[:, 0] = q[:, 1] = np.where(flip, -0.0, 0.0)
    q[:, 2], q[:, 3] = np.where(flip, -z, z), np.where(flip, -w, w)
    return q


def path_cdr(path_xyyaw: np.ndarray, t_ns: int, frame_id: str = "map") -> bytes:
    """nav_msgs/Path CDR of a planar path (N, 3), every pose with the header's stamp (`path_msg_from_xyyaw`)."""
    p = checked_poses(path_xyyaw, "a path")
    frame = frame_id.encode()
    head, o = _string(frame, 8)
    out = [_HEADER, _stamp(t_ns), head, struct.pack("<I", len(p))]
    o += 4
    if len(p):
        q = planar_quaternions(p[:, 2])
        dt0, o1 = _pose_dtype(len(frame) + 1, o)
        dt1, _ = _pose_dtype(len(frame) + 1, o1)  # o1 is 8-aligned: every later pose has this layout
        for sl, dt in ((slice(0, 1), dt0), (slice(1, len(p)), dt1)):
            rec = np.zeros(len(p[sl]), dt)
            rec["sec"], rec["nsec"] = int(t_ns // 1_000_000_000), int(t_ns % 1_000_000_000)
            rec["n_frame"], rec["frame"] = len(frame) + 1, frame
            rec["pose"][:, 0], rec["pose"][:, 1], rec["pose"][:, 3:] = p[sl, 0], p[sl, 1], q[sl]
            out.append(rec.tobytes())
    return b"".join(out)


def multidof_cdr(t_s: np.ndarray, poses_xyyaw: np.ndarray, vel: np.ndarray, acc: np.ndarray, t_ns: int,
                 frame_id: str = "map", joint_name: str = "base") -> bytes:
    """trajectory_msgs/MultiDOFJointTrajectory CDR from samples (`multidof_trajectory_msg`'s checks)."""
    t, p, v, a = checked_samples(t_s, poses_xyyaw, vel, acc)
    head, o = _string(frame_id.encode(), 8)
    name, o = _string(joint_name.encode(), o + 4)
    out = [_HEADER, _stamp(t_ns), head, struct.pack("<I", 1), name, struct.pack("<I", len(t))]
    o += 4
    if len(t):
        ns = np.array([int(round(ti * 1e9)) for ti in t], dtype=np.int64)
        q = planar_quaternions(p[:, 2])
        # an 8-aligned first point has the 184-byte layout like every later one; one 4 bytes off is 180 long
        first = len(t) if o % 8 == 0 else 1
        for sl, pad in ((slice(0, first), o % 8 == 0), (slice(first, len(t)), True)):
            rec = np.zeros(len(t[sl]), _point_dtype(pad))
            rec["n_tf"] = rec["n_vel"] = rec["n_acc"] = 1
            rec["tf"][:, 0], rec["tf"][:, 1], rec["tf"][:, 3:] = p[sl, 0], p[sl, 1], q[sl]
            rec["vel"][:, 0], rec["vel"][:, 1], rec["vel"][:, 5] = v[sl, 0], v[sl, 1], v[sl, 2]
            rec["acc"][:, 0], rec["acc"][:, 1], rec["acc"][:, 5] = a[sl, 0], a[sl, 1], a[sl, 2]
            rec["sec"], rec["nsec"] = ns[sl] // 1_000_000_000, ns[sl] % 1_000_000_000
            out.append(rec.tobytes())
    return b"".join(out)


def trajectory_cdr(traj: Any, hz: float, t_ns: int, frame_id: str = "map",
                   joint_name: str = "base") -> tuple[bytes, bytes]:
    """(nav_msgs/Path CDR of the input path, MultiDOFJointTrajectory CDR sampled at hz) of a
    motion.trajectory.Trajectory: `msgs.trajectory.trajectory_msgs_of`, serialised."""
    t, pose, vel, acc = traj.sample_grid(hz)
    return path_cdr(traj.path_map, t_ns, frame_id), multidof_cdr(t, pose, vel, acc, t_ns, frame_id, joint_name)
