"""nodes/trajectory_cdr.py against rosbags: the planner's path and trajectory CDR, byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import REPO

PATH, TRAJ = "nav_msgs/msg/Path", "trajectory_msgs/msg/MultiDOFJointTrajectory"


def _reference(t, poses, vel, acc, t_ns, frame, joint):
    """What the planner node published before: the rosbags messages of msgs/trajectory.py, serialised."""
    from mapg_robot.msgs.trajectory import multidof_trajectory_msg, path_msg_from_xyyaw
    from mapg_robot.msgs.typestore import serialize

    return (serialize(path_msg_from_xyyaw(poses, t_ns, frame), PATH),
            serialize(multidof_trajectory_msg(t, poses, vel, acc, t_ns, frame, joint), TRAJ))


def test_planned_trajectories_are_byte_identical_to_the_rosbags_messages():
    from mapg_robot.bench.motion_plan import sample_pairs
    from mapg_robot.config.app import load_config
    from mapg_robot.motion.narrow import drive_settings
    from mapg_robot.motion.planner import Planner
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.msgs.trajectory import trajectory_msgs_of
    from mapg_robot.msgs.typestore import serialize
    from mapg_robot.nodes.trajectory_cdr import trajectory_cdr

    cfg = load_config(None, environ={})
    planner = Planner.for_map(REPO / "logs" / "default.gt.yaml", cfg.planner, cfg.robot.base)
    for start, goal in sample_pairs(planner, 4, 3):
        plan = planner.plan(start, [goal])
        drive = drive_settings(plan.narrow, cfg.robot.base, cfg.planner, cfg.trajectory)
        traj = time_parameterize(plan.path_xyyaw, drive.base, drive.trajectory, costmap=planner.costmap,
                                 min_clearance_m=drive.min_clearance_m)
        for frame in ("map", "odom1"):  # the first trajectory point 8-aligned, and 4 bytes off
            path_msg, traj_msg = trajectory_msgs_of(traj, cfg.trajectory.sample_hz, 1_766_000_000_123_456_789, frame)
            assert trajectory_cdr(traj, cfg.trajectory.sample_hz, 1_766_000_000_123_456_789, frame) == (
                serialize(path_msg, PATH), serialize(traj_msg, TRAJ))


@pytest.mark.parametrize("n", [0, 1, 2, 7])
@pytest.mark.parametrize("frame", ["", "m", "ma", "map", "mapxy"])
def test_every_alignment_and_yaw_quadrant_matches(n, frame):
    from mapg_robot.nodes.trajectory_cdr import multidof_cdr, path_cdr

    rng = np.random.default_rng(n * 31 + len(frame))
    yaw = rng.uniform(-4.0, 4.0, n)
    yaw[: min(n, 5)] = np.array([0.0, np.pi, -np.pi / 2, -1e-17, 3.0])[: min(n, 5)]  # both quaternion branches, w < 0
    poses = np.c_[rng.normal(size=(n, 2)), yaw]
    t = np.cumsum(rng.uniform(0.01, 0.2, n))
    vel, acc = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    for joint in ("base", "b", "bas"):
        want = _reference(t, poses, vel, acc, 3_000_000_007, frame, joint)
        assert (path_cdr(poses, 3_000_000_007, frame), multidof_cdr(t, poses, vel, acc, 3_000_000_007, frame, joint)) \
            == want


def test_bad_samples_are_refused_as_before():
    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.trajectory_cdr import multidof_cdr, path_cdr

    p = np.zeros((3, 3))
    with pytest.raises(MapgError, match="strictly increasing"):
        multidof_cdr(np.array([0.0, 0.1, 0.1]), p, p, p, 0)
    with pytest.raises(MapgError, match="NaN"):
        path_cdr(np.array([[0.0, np.nan, 0.0]]), 0)
    with pytest.raises(MapgError, match="same length"):
        multidof_cdr(np.array([0.0, 0.1]), p, p, p, 0)


_ALPHABET = ["a", "Z", "0", "_", "/", " ", "é", "ß", "地", "图", "🤖", "\u00a0"]  # 1- to 4-byte UTF-8 characters


def _random_name(rng, max_len: int = 21) -> str:
    return "".join(rng.choice(_ALPHABET) for _ in range(int(rng.integers(0, max_len))))


def _random_samples(rng, n: int):
    yaw = rng.uniform(-40.0, 40.0, n)
    special = np.array([0.0, -0.0, np.pi, -np.pi, np.pi / 2, -np.pi / 2, 1e-300, -1e-17, 2 * np.pi, 1e6])
    k = rng.random(n) < 0.3
    yaw[k] = rng.choice(special, int(k.sum()))
    poses = np.c_[rng.normal(scale=20.0, size=(n, 2)), yaw]
    t = np.cumsum(rng.uniform(1e-4, 3.0, n)) + rng.uniform(0.0, 5.0)
    vel, acc = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    vel[rng.random((n, 3)) < 0.1] = -0.0
    return t, poses, vel, acc


@pytest.mark.parametrize("seed", range(12))
def test_random_inputs_are_byte_identical_to_rosbags_and_decode_back(seed):
    """Random lengths (0, 1 and more points), frame ids and joint names of any length and UTF-8 width (every
    alignment of the poses and points), yaws of every quadrant, stamps; then rosbags decodes the bytes to
    the same values."""
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.nodes.trajectory_cdr import multidof_cdr, path_cdr

    rng = np.random.default_rng(seed)
    for _ in range(20):
        n = int(rng.choice([0, 1, 2, 3, int(rng.integers(4, 60))]))
        t, poses, vel, acc = _random_samples(rng, n)
        frame, joint = _random_name(rng), _random_name(rng) or "base"
        t_ns = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 1_000_000_000))
        got = (path_cdr(poses, t_ns, frame), multidof_cdr(t, poses, vel, acc, t_ns, frame, joint))
        assert got == _reference(t, poses, vel, acc, t_ns, frame, joint), (n, frame, joint)
        path, traj = deserialize(got[0], PATH), deserialize(got[1], TRAJ)
        assert path.header.frame_id == frame and traj.header.frame_id == frame and traj.joint_names == [joint]
        assert len(path.poses) == len(traj.points) == n
        if n:
            assert [p.pose.position.x for p in path.poses] == poses[:, 0].tolist()
            assert [pt.velocities[0].angular.z for pt in traj.points] == vel[:, 2].tolist()
            assert traj.points[-1].time_from_start.nanosec == int(round(t[-1] * 1e9)) % 1_000_000_000


def test_non_finite_values_are_refused_like_the_message_builders():
    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.trajectory_cdr import multidof_cdr, path_cdr

    p, t = np.zeros((2, 3)), np.array([0.0, 0.1])
    for bad in (np.nan, np.inf, -np.inf):
        for k in range(3):
            q = p.copy()
            q[1, k] = bad
            with pytest.raises(MapgError, match="NaN or infinite"):
                path_cdr(q, 0)
            for args in ((t, q, p, p), (t, p, q, p), (t, p, p, q)):
                with pytest.raises(MapgError, match="NaN or infinite"):
                    multidof_cdr(*args, 0)
        with pytest.raises(MapgError, match="finite"):
            multidof_cdr(np.array([0.0, bad]), p, p, p, 0)
    with pytest.raises(MapgError, match="non-negative"):
        multidof_cdr(np.array([-0.1, 0.1]), p, p, p, 0)
    with pytest.raises(MapgError, match=r"\(N, 3\)"):
        path_cdr(np.zeros((2, 2)), 0)
