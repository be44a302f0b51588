"""The depth camera's obstacle layer (mapping/depth_layer.py): known answers on tiny grids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.mapping_maps import DepthObstaclesConfig, OccupancyConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.depth_layer import DepthLayer, depth_points_base, insert_depth
from mapg_robot.mapping.occupancy import OccupancyGridMap

RES = 0.05
CFG = DepthObstaclesConfig()
CAM = np.array([0.0, 0.0, 1.3])  # a head camera 1.3 m above the floor at the grid's origin


def layer_insert(layer: DepthLayer, points: list[tuple[float, float, float]]) -> None:
    insert_depth(layer, (-1.0, -1.0), RES, CAM, np.array(points, float), CFG, 0.0, 1.8, 3.5)


def cell(x: float, y: float) -> tuple[int, int]:
    return int(math.floor((y + 1.0) / RES)), int(math.floor((x + 1.0) / RES))


def test_an_overhang_is_marked_and_rays_passing_under_or_over_it_keep_it() -> None:
    layer = DepthLayer.empty((60, 80))  # x -1..3, y -1..2
    layer_insert(layer, [(1.01, 0.01, 1.0)])  # a handlebar 1 m up
    r, c = cell(1.01, 0.01)
    assert layer.L[r, c] == pytest.approx(CFG.hit_log_odds) and layer.occupied(0.5).sum() == 1
    assert layer.z_lo[r, c] == pytest.approx(1.0) and layer.z_hi[r, c] == pytest.approx(1.0)
    # the floor 2 m away: its ray crosses the handlebar's cell at 1.3 - 1.3 * 1.01 / 2.01 = 0.65 m
    layer_insert(layer, [(2.01, 0.01, 0.0)] * 3)
    assert layer.L[r, c] == pytest.approx(CFG.hit_log_odds)  # passed under it: still there
    layer_insert(layer, [(1.51, 0.01, 1.9)])  # the ceiling (above the robot): crosses over it at 1.7 m
    assert layer.L[r, c] == pytest.approx(CFG.hit_log_odds)
    assert layer.occupied(0.5).sum() == 1  # floor and ceiling returns mark nothing


def test_a_ray_through_the_heights_seen_clears_the_cell() -> None:
    layer = DepthLayer.empty((60, 120))  # x -1..5
    layer_insert(layer, [(1.01, 0.01, 1.0), (1.01, 0.01, 0.9)])  # one image, two heights: marked once
    r, c = cell(1.01, 0.01)
    assert layer.L[r, c] == pytest.approx(CFG.hit_log_odds)
    assert (layer.z_lo[r, c], layer.z_hi[r, c]) == pytest.approx((0.9, 1.0))
    floor = (4.38, 0.01, 0.0)  # its ray crosses x 1.01 at 1.3 * (1 - 1.01 / 4.38) = 1.0 m: the bar has gone
    layer_insert(layer, [floor])
    assert layer.L[r, c] == pytest.approx(CFG.hit_log_odds + CFG.miss_log_odds)
    layer_insert(layer, [floor])
    assert layer.L[r, c] == 0.0 and np.isnan(layer.z_lo[r, c]) and np.isnan(layer.z_hi[r, c])
    assert not layer.occupied(0.5).any()


def test_depth_image_to_base_points_drops_floor_range_and_body() -> None:
    K = np.array([[50.0, 0, 40.0], [0, 50.0, 30.0], [0, 0, 1.0]])
    depth = np.full((60, 80), 2.0, np.float32)  # a wall 2 m ahead of the optical axis
    depth[:5, :5] = np.nan
    depth[50:, :] = 5.0  # beyond max_range_m
    # optical frame (z forward, x right, y down) -> base_link (x forward, y left, z up), 1.2 m up
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], float)
    T[:3, 3] = (0.1, 0.0, 1.2)
    origin, pts = depth_points_base(depth, K, T, CFG, footprint_radius=0.44)
    assert origin == pytest.approx((0.1, 0.0, 1.2))
    assert len(pts) > 100 and np.allclose(pts[:, 0], 2.1)  # 2 m ahead of a camera 0.1 m forward
    assert pts[:, 2].min() > 1.2 - 30 / 50 * 2.0 - 1e-6  # rows below 50 (5 m) were dropped
    near = np.full((60, 80), 0.3, np.float32)  # within footprint + self_filter_m of base_link: the robot's arms
    assert len(depth_points_base(near, K, T, CFG, footprint_radius=0.44)[1]) == 0


def test_the_grid_marks_what_the_lidar_plane_misses_and_rebuild_carries_it() -> None:
    occ = OccupancyGridMap(config=OccupancyConfig())
    kf = np.eye(4)
    # a planar scan along +x ends at a wall at x = 3: free under the handlebar at x = 1.5
    occ.add_keyframe(0, kf, np.array([[3.0, y] for y in np.linspace(-0.3, 0.3, 13)]))
    v = occ.view()
    r, c = v.cells_of([[1.52, 0.02]])
    assert v.grid[r[0], c[0]] == 0
    occ.add_depth(0, kf, np.array([[1.52, 0.02, 1.0]]), (0.0, 0.0, 1.3))
    v = occ.view()
    assert v.grid[r[0], c[0]] == 100  # the lidar's free cell, the depth camera's obstacle
    moved = np.eye(4)
    moved[1, 3] = 1.0  # the keyframe re-optimised 1 m along +y
    occ.rebuild({0: moved})
    v = occ.view()
    r2, c2 = v.cells_of([[1.52, 1.02]])
    assert v.grid[r2[0], c2[0]] == 100 and v.grid[v.cells_of([[1.52, 0.02]])[0][0], c2[0]] != 100
    with pytest.raises(MapgError, match="add the keyframe first"):
        occ.add_depth(5, kf, np.zeros((1, 3)), (0, 0, 1))
    with pytest.raises(MapgError, match=r"shape \(N, 3\)"):
        occ.add_depth(0, kf, np.zeros((1, 2)), (0, 0, 1))
