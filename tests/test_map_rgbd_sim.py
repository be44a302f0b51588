"""RGB-D front ends on a short simulated full-profile log, streamed as the mapping pipeline does."""

from __future__ import annotations

from pathlib import Path

import pytest

from mapg_robot.config.app import load_config
from mapg_robot.mapping.rgbd import RgbdStream
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from tests.test_map_lidar3d import REPO_CONFIGS
from tests.test_map_lidar3d_sim import DURATION_S, feed_tf_odom, full_log, motion_errors, read_log  # noqa: F401

CAMERA_TOPICS = {"/zed/zed_node/depth/depth_registered", "/zed/zed_node/rgb/image_rect_color",
                 "/zed/zed_node/rgb/camera_info"}


@pytest.mark.parametrize("method", ["kiss", "open3d"])
def test_rgbd_stream_on_a_simulated_log(full_log: Path, method: str):
    cfg = load_config(REPO_CONFIGS / "mapping_rgbd.yaml", environ={})
    cfg.mapping.sensors.rgbd = cfg.mapping.sensors.rgbd.model_copy(update={"method": method})
    tf, wheel = StaticTf(), PoseBuffer()
    stream = RgbdStream(cfg, tf, wheel)
    steps = []
    for topic, msg, log_time_ns in read_log(full_log, CAMERA_TOPICS):
        feed_tf_odom(topic, msg, tf, wheel)
        steps += stream.process(topic, msg, log_time_ns)
    steps += stream.finish()
    # 15 Hz camera, min_interval_s 0.19: every third frame is registered, the others counted
    assert len(steps) == int(DURATION_S * 5) and stream.stats.skipped == int(DURATION_S * 10)
    assert stream.sync.dropped == 0
    assert sum(s.ok for s in steps) >= 0.9 * len(steps)
    # each step used an interpolated wheel pose (frames wait for /odom to cover their stamp)
    assert all(s.T_odom_base_wheel is not None for s in steps)
    err_t, err_yaw = motion_errors(full_log, steps)
    assert err_t < 0.03 and err_yaw < 1.0, (err_t, err_yaw)
