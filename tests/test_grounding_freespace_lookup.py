"""FreeSpace.lookup: a window partly outside the grid is filled through slices (no boolean np.ix_
assignment, 0.2 ms of a density's free-space mask at 30 k cells), with the values of the per-cell rule."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding import freespace as F
from mapg_robot.grounding.freespace import FreeSpace


def _grid_fs(rng, h, w):
    fs = FreeSpace.__new__(FreeSpace)  # lookup reads origin, resolution and shape only
    grid = rng.random((h, w)) < 0.5
    object.__setattr__(fs, "origin", (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3))))
    object.__setattr__(fs, "resolution", 0.05)
    object.__setattr__(fs, "free", grid)  # the shape
    return fs, grid


def _want(fs, grid, xs, ys, fill):
    cols = np.floor((xs - fs.origin[0]) / fs.resolution).astype(np.int64)
    rows = np.floor((ys - fs.origin[1]) / fs.resolution).astype(np.int64)
    okc, okr = (cols >= 0) & (cols < grid.shape[1]), (rows >= 0) & (rows < grid.shape[0])
    out = np.full((rows.size, cols.size), fill)
    if okc.any() and okr.any():
        out[np.ix_(okr, okc)] = grid[np.ix_(rows[okr], cols[okc])]
    return out


def test_windows_inside_across_and_off_the_grid_and_unaligned_points():
    rng = np.random.default_rng(5)
    for trial in range(2000):
        h, w = (int(v) for v in rng.integers(5, 60, 2))
        fs, grid = _grid_fs(rng, h, w)
        r0, c0 = (int(v) for v in rng.integers(-20, 70, 2))
        nh, nw = (int(v) for v in rng.integers(1, 80, 2))
        xs = fs.origin[0] + (np.arange(c0, c0 + nw) + 0.5) * fs.resolution
        ys = fs.origin[1] + (np.arange(r0, r0 + nh) + 0.5) * fs.resolution
        if trial % 3 == 0:  # points that are not cell centers (repeated and skipped cells)
            xs = np.sort(rng.uniform(fs.origin[0] - 1, fs.origin[0] + 4, nw))
        fill = bool(trial % 2)
        got = fs.lookup(grid, xs, ys, fill)
        want = _want(fs, grid, xs, ys, fill)
        assert got.dtype == want.dtype and np.array_equal(got, want), trial


def test_an_aligned_window_across_the_edge_takes_no_fancy_index(monkeypatch):
    rng = np.random.default_rng(1)
    fs, grid = _grid_fs(rng, 40, 30)
    xs = fs.origin[0] + (np.arange(-5, 20) + 0.5) * fs.resolution  # 5 columns left of the grid
    ys = fs.origin[1] + (np.arange(30, 50) + 0.5) * fs.resolution  # 10 rows above it
    want = _want(fs, grid, xs, ys, False)

    def no_ix(*a):
        raise AssertionError("np.ix_ used for an aligned window")

    monkeypatch.setattr(F.np, "ix_", no_ix)
    got = fs.lookup(grid, xs, ys, False)
    monkeypatch.undo()
    np.testing.assert_array_equal(got, want)
    assert got[:, :5].sum() == 0 and got[10:].sum() == 0


@pytest.mark.parametrize("fill", [False, True])
def test_a_window_wholly_outside_is_the_fill(fill):
    fs, grid = _grid_fs(np.random.default_rng(2), 10, 10)
    xs = fs.origin[0] + (np.arange(20, 25) + 0.5) * fs.resolution
    ys = fs.origin[1] + (np.arange(0, 4) + 0.5) * fs.resolution
    assert (fs.lookup(grid, xs, ys, fill) == fill).all()
