"""Voxel height map: insert, occupancy and max-height queries, keyframe rebuild, Open3D export."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.mapping.voxels import VoxelError, VoxelMap
from mapg_robot.msgs.geometry import se2_matrix


def table_points() -> np.ndarray:
    """A 1 x 0.6 m table top at 0.75 m around (2, 1) plus a leg and a floor point."""
    x, y = np.meshgrid(np.linspace(1.52, 2.48, 25), np.linspace(0.72, 1.28, 15))
    top = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.74)])
    leg = np.column_stack([np.full(10, 1.53), np.full(10, 0.73), np.linspace(0.02, 0.7, 10)])
    return np.vstack([top, leg, [[-3.0, -2.0, 0.01]]])


def test_max_height_and_occupied_queries():
    v = VoxelMap(0.05)
    v.insert(table_points())
    h = v.max_height_at([[2.0, 1.0], [1.53, 0.73], [5.0, 5.0], [-2.99, -1.99]])
    assert h[0] == pytest.approx(0.75) and h[1] == pytest.approx(0.75) and math.isnan(h[2])
    assert h[3] == pytest.approx(0.05)  # negative coordinates hash correctly
    below = v.max_height_at([[1.53, 0.73]], z_max=0.5)  # the leg only
    assert below[0] == pytest.approx(0.5)
    assert v.occupied(np.array([[2.0, 1.0, 0.74], [2.0, 1.0, 0.3]])).tolist() == [True, False]
    img = v.height_image(0.1, (0.0, 0.0), (30, 30))  # row 0 = lowest y
    assert img[10, 20] == pytest.approx(0.75) and math.isnan(img[25, 5])
    with pytest.raises(VoxelError, match="shape"):
        v.insert(np.zeros((4, 2)))


def test_rebuild_and_open3d_export(tmp_path):
    import open3d as o3d

    v = VoxelMap(0.05)
    v.add_keyframe(0, se2_matrix(0.0, 0.0, 0.0), np.array([[1.0, 0.0, 0.52]]))
    assert v.max_height_at([[1.01, 0.01]])[0] == pytest.approx(0.55)
    v.rebuild({0: se2_matrix(0.0, 0.0, math.pi / 2)})
    assert math.isnan(v.max_height_at([[1.01, 0.01]])[0])
    assert v.max_height_at([[0.01, 1.01]])[0] == pytest.approx(0.55)
    v.insert(table_points())
    grid = v.to_open3d()
    assert len(grid.get_voxels()) == len(v) and grid.voxel_size == pytest.approx(0.05)
    centers = np.array([grid.get_voxel_center_coordinate(vx.grid_index) for vx in grid.get_voxels()])
    assert np.allclose(np.sort(centers, axis=0), np.sort(v.centers(), axis=0), atol=1e-6)
    path = v.save(tmp_path / "voxels.ply")
    assert len(o3d.io.read_voxel_grid(str(path)).get_voxels()) == len(v)
    assert not list(tmp_path.glob(".*"))
