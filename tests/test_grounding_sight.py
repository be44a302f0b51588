"""The vectorised line-of-sight search picks the very candidate the one-by-one test picks."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.sight import first_in_sight, line_of_sight


def _space(seed: int) -> FreeSpace:
    rng = np.random.default_rng(seed)
    free = np.ones((60, 80), bool)
    for _ in range(12):  # walls and boxes
        r, c = rng.integers(0, 60), rng.integers(0, 80)
        free[r:r + rng.integers(1, 12), c:c + rng.integers(1, 12)] = False
    return FreeSpace.from_masks((-1.3, 0.7), 0.05, ~free, np.ones_like(free))


@pytest.mark.parametrize("seed", range(12))
def test_same_pick_as_the_loop(seed):
    fs = _space(seed)
    rng = np.random.default_rng(100 + seed)
    x0, y0 = fs.origin
    for _ in range(20):
        g = np.array([x0 + rng.uniform(-0.2, 4.2), y0 + rng.uniform(-0.2, 3.2)])  # sometimes off the grid
        starts = np.column_stack([x0 + rng.uniform(0, 4.0, 90), y0 + rng.uniform(0, 3.0, 90)])
        want = next((k for k in range(len(starts)) if line_of_sight(fs, starts[k], g)), None)
        assert first_in_sight(fs, starts, g) == want


def test_zero_length_and_empty():
    fs = _space(0)
    rows, cols = np.nonzero(fs.free)
    p = np.array([fs.origin[0] + (cols[0] + 0.5) * 0.05, fs.origin[1] + (rows[0] + 0.5) * 0.05])
    assert first_in_sight(fs, p[None, :], p) == (0 if line_of_sight(fs, p, p) else None)
    assert first_in_sight(fs, np.zeros((0, 2)), p) is None
