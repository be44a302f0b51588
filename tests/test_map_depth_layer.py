"""The depth obstacle layer on the default log end to end: what the head camera adds to the 2D
lidar's grid lies on true obstacles, and a depth image that does not fit its CameraInfo adds nothing."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"


def _map(camera_info_size: tuple[int, int] | None = None):
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.sim.world import build_world

    cfg = load_config(None, environ={})
    start = build_world(7).start_xy_yaw  # the default log's world: map = world frame
    cfg = cfg.model_copy(update={"mapping": cfg.mapping.model_copy(update={"start_pose": tuple(start)})})
    mp = Mapper(cfg, load_calibration(cfg.robot.id))
    for m in read_messages(LOG):
        if mp.ignores(m.topic):
            continue
        msg = deserialize(m.cdr, m.msgtype)
        if camera_info_size is not None and m.topic == cfg.robot.camera.info_topic:
            msg.height, msg.width = camera_info_size
        mp.feed(m.topic, msg, m.log_time_ns)
    mp.finish()
    return mp


def _distance_to_true_obstacles(view, xy: np.ndarray) -> np.ndarray:
    from scipy import ndimage

    from mapg_robot.mapping.occupancy import load_map

    gt = load_map(REPO / "logs" / "default.gt.yaml")
    dist = ndimage.distance_transform_edt(gt.grid != 100) * gt.resolution
    r, c = gt.cells_of(xy)
    ok = (r >= 0) & (r < gt.grid.shape[0]) & (c >= 0) & (c < gt.grid.shape[1])
    assert ok.all()
    return dist[r, c]


@pytest.fixture(scope="module")
def mapped():
    return _map()


def test_the_depth_camera_adds_true_obstacles_the_lidar_plane_missed(mapped):
    view, lidar = mapped.occupancy.view(), mapped.occupancy.view(depth=False)
    added = (view.grid == 100) & (lidar.grid != 100)
    assert added.sum() > 1000  # table tops, handlebars, lamp shades, the far sides of furniture
    rc = np.argwhere(added)
    xy = (rc[:, ::-1] + 0.5) * view.resolution + np.asarray(view.origin_xy)
    d = _distance_to_true_obstacles(view, xy)
    assert np.mean(d <= 0.10) > 0.99, np.percentile(d, [50, 90, 99])
    assert len(mapped.graph.rooms) == 6  # rooms are segmented on the lidar's walls, not on furniture tops


def test_depth_images_that_do_not_fit_the_camera_info_are_counted_and_dropped():
    mp = _map(camera_info_size=(45, 80))  # the log's images are 160 x 90
    view, lidar = mp.occupancy.view(), mp.occupancy.view(depth=False)
    assert np.array_equal(view.grid, lidar.grid)
    assert mp.stats.depth_images_bad > 0 and mp.stats.bad_messages == 0
