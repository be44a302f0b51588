"""A live snapshot re-integrates the grid after keyframes moved only when it is allowed to (the mapping node
rations re-integrations by their own CPU cost, mapping_node.rebuild_cpu_share); a later allowed one catches up."""

from __future__ import annotations

import numpy as np

from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"


def test_a_held_back_rebuild_keeps_the_grid_and_a_later_one_moves_it():
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize

    cfg = load_config(None)
    mapper = Mapper(cfg, load_calibration(cfg.robot.id))
    first = None
    for m in read_messages(LOG):
        first = first or m.log_time_ns
        if m.log_time_ns - first > 20e9:
            break
        if not mapper.ignores(m.topic):
            mapper.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
    assert mapper.snapshot(rooms=False) is not None
    view0 = mapper.occupancy.view()
    grid0, origin0, rebuilds0 = view0.grid.copy(), tuple(view0.origin_xy), mapper.live.rebuilds
    kfs = mapper.pose_graph.keyframes
    assert len(kfs) >= 5
    for kf in kfs:  # what a loop closure does: every keyframe moves (here 10 cm along x)
        kf.T_map_base = kf.T_map_base.copy()
        kf.T_map_base[0, 3] += 0.10
    mapper.snapshot(rooms=False, rebuild=False)
    assert mapper.live.rebuilds == rebuilds0 and np.array_equal(mapper.occupancy.view().grid, grid0)
    mapper.snapshot(rooms=False, rebuild=True)
    assert mapper.live.rebuilds == rebuilds0 + 1
    view1 = mapper.occupancy.view()

    def wall_x(grid, origin, res):
        return origin[0] + (np.argwhere(grid == 100)[:, 1] + 0.5) * res

    x0, x1 = wall_x(grid0, origin0, view0.resolution), wall_x(view1.grid, view1.origin_xy, view1.resolution)
    assert abs(len(x1) - len(x0)) < 0.05 * len(x0)
    assert abs(np.mean(x1) - np.mean(x0) - 0.10) < 0.03  # the same walls, 10 cm further along +x
