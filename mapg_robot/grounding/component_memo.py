"""A directional clause's frame-independent kernel part, kept for the corrective retry that changes its frame.

"2.4 m behind the oven" is a von Mises-Fisher direction plus a metric term on the distance beyond
the oven's box along the ray from its center (`KernelSpec.surface_metric`). When the intrinsic
reading fails the Verifier's checks, the retry ("the other frame") turns the direction only: each
candidate's metric grid is the one the first attempt made, on the cells both windows share, and
that grid was ≈ 2/3 of the directional kernel's cost (the ray's length through the box in float64).
`ComponentMemo` keeps a density's metric grids by (`KernelSpec.metric_key`, cell size) with their
cells' centers; the retry's density takes them from its first attempt's memo: the same window (the
coarse focus) as they are, a shifted one (the focused fine window) through `fine_reuse.assemble`
(shared cells copied, the rest evaluated with the very function). The metric is an element-wise
function of a cell's center, so every value is bit for bit the one a fresh evaluation gives
(tests/test_grounding_speed_metric_reuse.py).
"""

from __future__ import annotations

import numpy as np

from mapg_robot.grounding.fine_reuse import assemble


class ComponentMemo:
    """One density's surface-metric grids (see the module docstring); `old`: its first attempt's memo."""

    def __init__(self, old: "ComponentMemo | None" = None) -> None:
        self.old = old
        self.grids: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # key -> (X, Y, grid)
        self.taken = 0  # grids taken from `old` (for tests and the ledger's timings)

    def metric(self, spec, X: np.ndarray, Y: np.ndarray, res: float) -> np.ndarray | None:
        """The spec's metric grid on the cells (X (1, W), Y (H, 1)) from the first attempt, or None."""
        key = spec.metric_key()
        if key is None or self.old is None:
            return None
        hit = self.old.grids.get((key, res))
        if hit is None:
            return None
        oX, oY, grid = hit
        if oX.shape == X.shape and oY.shape == Y.shape and np.array_equal(oX, X) and np.array_equal(oY, Y):
            self.taken += 1
            return grid  # read-only: the caller adds it to the direction's grid into a new one
        got = assemble([grid], oX, oY, X, Y, res, lambda xs, ys, shape: [spec.surface_metric(xs, ys)])
        if got is None:
            return None
        self.taken += 1
        return got[0]

    def keep(self, spec, X: np.ndarray, Y: np.ndarray, res: float, grid: np.ndarray) -> None:
        """Keep a grid `spec.surface_metric` made on these cells (made read-only: it is shared)."""
        key = spec.metric_key()
        if key is None or not isinstance(grid, np.ndarray) or grid.shape != (Y.shape[0], X.shape[1]):
            return
        grid.setflags(write=False)
        self.grids[(key, res)] = (X, Y, grid)
