"""Line of sight on the free-space grid, for base poses facing a goal (goals.nav_pose).

`line_of_sight(fs, a, b)`: the segment a -> b runs through free cells, then (if b is not free)
stays off free space, so a pose may face a goal on a table top but not one behind a wall or
another piece of furniture. Samples every half cell (numpy's linspace, end points included).
`first_in_sight(fs, starts, b)` is the index of the first start with a line of sight to b (None
without one): the same test for many candidate poses at once, in chunks, instead of one Python
round per candidate (a nav pose often tries tens of cells before one sees the goal).
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.grounding.freespace import FreeSpace

#: Candidates tested per vectorised round: the first few usually decide (on the 500-object latency
#: scene the first 8 in 57 of 105 nav poses), else often none sees the goal (35 of 105), and then one
#: round over the rest costs less than many (each start's test is its own: rounds change nothing).
CHUNKS = (8, 24)


def line_of_sight(fs: FreeSpace, a: np.ndarray, b: np.ndarray) -> bool:
    """True when the segment a -> b runs through free cells, then (if b is not free) stays off free space."""
    length = float(np.hypot(*(b - a)))
    n = max(2, int(math.ceil(length / (0.5 * fs.resolution))) + 1)
    t = np.linspace(0.0, 1.0, n)
    pts = a[None, :] + t[:, None] * (b - a)[None, :]
    cols = np.floor((pts[:, 0] - fs.origin[0]) / fs.resolution).astype(int)
    rows = np.floor((pts[:, 1] - fs.origin[1]) / fs.resolution).astype(int)
    ok = (rows >= 0) & (rows < fs.shape[0]) & (cols >= 0) & (cols < fs.shape[1])
    if not ok.all():
        return False
    free = fs.free[rows, cols]
    blocked = np.nonzero(~free)[0]
    return blocked.size == 0 or bool((~free[blocked[0]:]).all())


def _sight_chunk(fs: FreeSpace, starts: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(K,) line_of_sight(fs, starts[k], b) for each start, with the same samples."""
    d = b[None, :] - starts  # (K, 2)
    length = np.hypot(d[:, 0], d[:, 1])
    n = np.maximum(2, np.ceil(length / (0.5 * fs.resolution)).astype(int) + 1)
    i = np.arange(int(n.max()))[None, :]
    valid = i < n[:, None]
    t = i * (1.0 / (n - 1))[:, None]  # linspace(0, 1, n): i * step, the last sample exactly 1
    t[np.arange(len(n)), n - 1] = 1.0
    px = starts[:, 0:1] + t * d[:, 0:1]
    py = starts[:, 1:2] + t * d[:, 1:2]
    cols = np.floor((px - fs.origin[0]) / fs.resolution).astype(int)
    rows = np.floor((py - fs.origin[1]) / fs.resolution).astype(int)
    inb = (rows >= 0) & (rows < fs.shape[0]) & (cols >= 0) & (cols < fs.shape[1])
    ok = (inb | ~valid).all(axis=1)
    free = np.zeros(rows.shape, bool)
    free[inb] = fs.free[rows[inb], cols[inb]]
    blocked = valid & ~free
    first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), n)
    free_after = (valid & free & (i > first[:, None])).any(axis=1)
    return ok & ~free_after


def first_in_sight(fs: FreeSpace, starts: np.ndarray, b: np.ndarray) -> int | None:
    """Index of the first of `starts` (K, 2) with a line of sight to b, None when none has one."""
    b = np.asarray(b, float)
    k0, n = 0, len(starts)
    for size in (*CHUNKS, n):
        if k0 >= n:
            break
        seen = np.flatnonzero(_sight_chunk(fs, np.asarray(starts[k0:k0 + size], float), b))
        if seen.size:
            return k0 + int(seen[0])
        k0 += size
    return None
