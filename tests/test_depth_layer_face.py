"""The depth obstacle layer marks the cell behind a surface, as the lidar's rays do (occupancy_rays.raycast):
a point on a face marks the cell half a cell beyond it along the camera's ray, so the occupied edge is
not a cell in front of the face when the face lies in a cell's far half (docs/decisions.md)."""

from __future__ import annotations

import numpy as np

from mapg_robot.config.mapping_maps import DepthObstaclesConfig
from mapg_robot.mapping.depth_layer import DepthLayer, insert_depth


def _marked_columns(face_x: float) -> set[int]:
    layer = DepthLayer.empty((10, 40))
    cfg = DepthObstaclesConfig()
    ys = np.linspace(0.12, 0.38, 6)  # a vertical face at x = face_x, seen straight on, 0.3-0.6 m high
    pts = np.array([[face_x, y, z] for y in ys for z in (0.3, 0.45, 0.6)])
    insert_depth(layer, (0.0, 0.0), 0.05, np.array([0.0, 0.25, 0.5]), pts, cfg, 0.0, 1.8, 3.5)
    return set(np.nonzero(layer.occupied(0.5).any(axis=0))[0].tolist())


def test_a_face_in_a_cells_near_half_marks_that_cell():
    assert _marked_columns(1.01) == {20}  # cell [1.00, 1.05): its centre 1.025 is behind the face


def test_a_face_in_a_cells_far_half_marks_the_cell_behind_it():
    assert _marked_columns(1.04) == {21}  # cell [1.00, 1.05)'s centre is in front of the face: not an obstacle
