"""grounding.raster.polygon_cells gives exactly skimage.draw.polygon's cells."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.raster import polygon_cells

skdraw = pytest.importorskip("skimage.draw")


def _same(r, c, shape):
    want = skdraw.polygon(r, c, shape)
    got = polygon_cells(r, c, shape)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


@pytest.mark.parametrize("seed", range(40))
def test_random_polygons(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 12))
    r, c = rng.uniform(-5, 45, n), rng.uniform(-5, 45, n)
    if seed % 3 == 0:  # vertices and edges on integer coordinates (boundary cases)
        r, c = np.round(r), np.round(c)
    if seed % 4 == 1:  # cell-centre offsets as the grounding code uses them
        r, c = np.round(r) - 0.5, np.round(c) - 0.5
    _same(r, c, (40, 40) if seed % 2 else (33, 57))


@pytest.mark.parametrize("r, c", [([2, 2, 8, 8], [1, 9, 9, 1]), ([0, 0, 0], [0, 5, 9]), ([3.5], [4.5]),
                                  ([-10, -10, -2, -2], [0, 5, 5, 0]), ([50, 60, 60], [50, 50, 60]),
                                  ([0, 0, 39, 39], [0, 39, 39, 0]), ([5, 5, 5.0000001, 5.0000001], [1, 8, 8, 1])])
def test_edge_cases(r, c):
    _same(np.array(r, float), np.array(c, float), (40, 40))


def test_room_polygons_of_the_default_map():
    import json
    from pathlib import Path

    doc = json.loads((Path(__file__).resolve().parent.parent / "logs" / "default.gt.json").read_text())
    for room in doc["rooms"]:
        p = np.array(room["polygon"], float)
        for res, (ox, oy) in ((0.05, (-1.0, -1.0)), (0.1, (0.3, -0.7)), (0.2, (0.0, 0.0))):
            _same((p[:, 1] - oy) / res - 0.5, (p[:, 0] - ox) / res - 0.5, (300, 300))
