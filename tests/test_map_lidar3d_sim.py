"""3D lidar front end on a short simulated full-profile log: real PointCloud2, /tf_static and /odom."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mapg_robot.config.app import load_config
from mapg_robot.mapping.lidar3d import Lidar3DFrontEnd
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix
from mapg_robot.msgs.nav import odometry_to_matrix
from tests.test_map_lidar3d import REPO_CONFIGS

DURATION_S = 4.0
_LOGS: dict[str, Path] = {}  # one log per session, shared with tests/test_map_rgbd_sim.py


@pytest.fixture(scope="session")
def full_log(tmp_path_factory) -> Path:
    """4 s of `mapg sim --seed 7 --profile full` (3D lidar 10 Hz, RGB-D 640x360 15 Hz): ~8 s to write."""
    from mapg_robot.config.robot import RobotConfig
    from mapg_robot.config.sim import SimConfig
    from mapg_robot.sim.record import simulate

    if "full" not in _LOGS:
        path = tmp_path_factory.mktemp("fullsim") / "s7_full.mcap"
        simulate(SimConfig(seed=7, profile="full", duration_s=DURATION_S), RobotConfig(), path)
        _LOGS["full"] = path
    return _LOGS["full"]


def read_log(path: Path, topics: set[str]):
    """(topic, msg, log_time_ns) in log order, with /tf_static and /odom folded into the returned buffers."""
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.msgs.typestore import deserialize

    for m in read_messages(path, topics=topics | {"/tf_static", "/odom"}):
        yield m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns


def feed_tf_odom(topic: str, msg, tf: StaticTf, wheel: PoseBuffer) -> bool:
    if topic == "/tf_static":
        for t in msg.transforms:
            tf.add(t.header.frame_id, t.child_frame_id, transform_to_matrix(t.transform))
        return True
    if topic == "/odom":
        wheel.add(ns_from_stamp(msg.header.stamp), odometry_to_matrix(msg))
        return True
    return False


def motion_errors(path: Path, steps) -> tuple[float, float]:
    """Max translation (m) and yaw (deg) error of the motion since the first step, against ground truth."""
    a = np.array(json.loads(path.with_suffix(".gt.json").read_text())["trajectory"])
    slerp = Slerp(a[:, 0], Rotation.from_quat(a[:, 4:8]))

    def gt(t_ns: int) -> np.ndarray:
        t = t_ns * 1e-9
        T = np.eye(4)
        T[:3, :3] = slerp([t]).as_matrix()[0]
        T[:3, 3] = [np.interp(t, a[:, 0], a[:, k]) for k in (1, 2, 3)]
        return T

    G0, E0 = gt(steps[0].stamp_ns), steps[0].T_odom_base
    err_t, err_yaw = 0.0, 0.0
    for s in steps:
        Dg, De = np.linalg.inv(G0) @ gt(s.stamp_ns), np.linalg.inv(E0) @ s.T_odom_base
        err_t = max(err_t, float(np.linalg.norm(Dg[:2, 3] - De[:2, 3])))
        dyaw = np.arctan2(De[1, 0], De[0, 0]) - np.arctan2(Dg[1, 0], Dg[0, 0])
        err_yaw = max(err_yaw, abs(float(np.degrees((dyaw + np.pi) % (2 * np.pi) - np.pi))))
    return err_t, err_yaw


def test_lidar3d_preset_on_a_simulated_log(full_log: Path):
    cfg = load_config(REPO_CONFIGS / "mapping_lidar3d.yaml", environ={}).mapping.sensors.lidar3d
    tf, wheel = StaticTf(), PoseBuffer()
    front = Lidar3DFrontEnd(cfg, wheel)
    steps = []
    for topic, msg, _ in read_log(full_log, {"/points"}):
        if not feed_tf_odom(topic, msg, tf, wheel):
            steps.append(front.process(front.frame_from_msg(msg, tf)))
    assert len(steps) == int(DURATION_S * 10) and all(s is not None and s.ok for s in steps)
    assert all(len(s.points_base) > 500 for s in steps)
    assert front.stats.points_out_of_range + front.stats.points_cropped > 0 and front.stats.points_nonfinite == 0
    err_t, err_yaw = motion_errors(full_log, steps)
    assert err_t < 0.03 and err_yaw < 1.0, (err_t, err_yaw)  # KISS-ICP on 16 rings: ~2 cm per metre
