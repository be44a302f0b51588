"""The map picture: written atomically, with the map and the trajectory actually drawn."""

from __future__ import annotations

import numpy as np

from mapg_robot.scenegraph.groundtruth import from_groundtruth
from mapg_robot.viz.map_png import render_map_png
from tests.conftest import REPO


def test_render_ground_truth_map(tmp_path):
    import matplotlib.image as mpimg

    g = from_groundtruth(REPO / "logs/default.gt.json")
    grid = np.full((200, 240), -1, dtype=np.int8)
    grid[20:180, 20:220] = 0
    grid[20:180, 20] = 100
    traj = np.stack([np.linspace(1, 9, 50), np.linspace(1, 8, 50)], 1)
    out = render_map_png(tmp_path / "map.png", grid, 0.05, (0.0, 0.0), g, traj, [(traj[3], traj[40])], title="t")
    img = mpimg.imread(out)
    assert img.shape[0] > 500 and img.shape[1] > 500
    assert img[..., :3].std() > 0.05  # not a blank canvas
    assert not list(tmp_path.glob("*.tmp*"))
