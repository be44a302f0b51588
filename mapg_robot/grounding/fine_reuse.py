"""A corrective retry's fine clause grids, taken from its first attempt where the clause is unchanged.

"The other frame" changes one clause; the others ("1.9 m from the sofa", "0.5 m from the fridge")
have the same kernels, and the retry's fine window is the first one's moved by a few coarse cells
(90-96 % of the cells shared on the 500-object latency scene). On the focused (coarse-to-fine)
window every grid of a clause is an element-wise function of its cell's center: each candidate's
log is its kernel at (X[c], Y[r]) plus a fixed offset (log B(o) - log Z_o from the coarse window,
not a normaliser over this window), and the mixture (`grid_logs.log_mixture_sum`: maximum, exp of
the differences, their sum, log) works cell by cell. So a clause whose kernels (`content_key`),
offsets and cell size are the first attempt's takes its candidates' logs, their exps, maximum and
sum and the mixture on the cells both windows share (their float32 centers compared, not assumed),
and evaluates only the cells around them (in two rounds), with the very operations: bit for bit the grids a
fresh evaluation gives (tests/test_grounding_speed_retry.py). Kernels that are not element-wise
(a room's distance transform) and windows that share less than MIN_SHARED of their cells are
evaluated whole.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

#: Kernel kinds whose grid value at a cell depends only on that cell's center (not "region").
ELEMENTWISE = frozenset({"dirmetric", "vertical", "on", "inside", "near", "ring", "between", "extremal"})
#: Take the first attempt's grids only when at least this share of the new window's cells is shared.
MIN_SHARED = 0.5


@dataclass
class FineRecord:
    """A density's fine clause grids on its (focused) window, for a retry to take from."""

    X: np.ndarray  # (1, W) float32 cell centers
    Y: np.ndarray  # (H, 1)
    res: float
    clauses: list[tuple]  # per clause: (content keys, offsets, candidate logs, clause log, (exps, m, sum))


def _span(n_new: int, n_old: int, shift: int) -> tuple[int, int]:
    """New-window indices [a, b) whose cells (index + shift in the old window) the old one holds."""
    return max(0, -shift), min(n_new, n_old - shift)


def _outside(n: int, a: int, b: int) -> np.ndarray:
    """Indices of 0..n-1 outside [a, b) (np.r_[0:a, b:n], without its index-expression parsing)."""
    return np.concatenate((np.arange(0, a), np.arange(b, n)))


def assemble(olds: Sequence[np.ndarray], oX: np.ndarray, oY: np.ndarray, X: np.ndarray, Y: np.ndarray, res: float,
             evaluate: Callable[[np.ndarray, np.ndarray, tuple[int, int]], Sequence[np.ndarray]]
             ) -> list[np.ndarray] | None:
    """Element-wise grids on the window (X, Y): the old ones' values (on the window oX, oY, same cell
    size) on the cells both share (their float32 centers compared, not assumed), `evaluate(Xs, Ys,
    shape)` (the same grids, in the same order, on a sub-window) on the rest, in two rounds; None when
    they share less than MIN_SHARED of the new window's cells."""
    h, w = Y.shape[0], X.shape[1]
    oh, ow = oY.shape[0], oX.shape[1]
    dc = int(round((float(X[0, 0]) - float(oX[0, 0])) / res))
    dr = int(round((float(Y[0, 0]) - float(oY[0, 0])) / res))
    c0, c1 = _span(w, ow, dc)
    r0, r1 = _span(h, oh, dr)
    if c1 <= c0 or r1 <= r0 or (c1 - c0) * (r1 - r0) < MIN_SHARED * h * w:
        return None
    if not (np.array_equal(X[:, c0:c1], oX[:, c0 + dc:c1 + dc]) and np.array_equal(Y[r0:r1], oY[r0 + dr:r1 + dr])):
        return None
    grids = [np.empty((h, w), dtype=a.dtype) for a in olds]
    for new, a in zip(grids, olds):
        new[r0:r1, c0:c1] = a[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
    rows, cols = _outside(h, r0, r1), _outside(w, c0, c1)
    # the rest in two rounds: the rows outside the shared block (whole width), then the columns
    # outside it on the shared rows; the cells' centers gathered, each value still its cell's own
    for rsel, csel, xs, ys in ((rows, slice(0, w), X, Y[rows]), (slice(r0, r1), cols, X[:, cols], Y[r0:r1])):
        if ys.shape[0] == 0 or xs.shape[1] == 0:
            continue
        for new, a in zip(grids, evaluate(xs, ys, (ys.shape[0], xs.shape[1]))):
            if isinstance(rsel, np.ndarray):
                new[rsel, csel] = a
            else:
                new[rsel][:, csel] = a
    return grids


def reuse_clause(old: FineRecord | None, ci: int, specs: Sequence, keys: list, offsets: Sequence[float],
                 X: np.ndarray, Y: np.ndarray, res: float,
                 evaluate: Callable[[np.ndarray, np.ndarray, tuple[int, int]], tuple]) -> tuple | None:
    """Clause `ci`'s (candidate logs, clause log, (exps, m, sum)) on the window (X, Y), from `old`
    where it holds this clause on shared cells, `evaluate(Xs, Ys, shape)` (the same triple on a
    sub-window) on the rest; None when the first attempt's grids cannot be taken (see module)."""
    if old is None or ci >= len(old.clauses) or old.res != res:
        return None
    o_keys, o_offsets, o_cands, o_clause, o_mix = old.clauses[ci]
    if list(o_offsets) != list(offsets) or o_keys != keys or any(s.kind not in ELEMENTWISE for s in specs):
        return None
    single = len(specs) == 1

    def flat(cands, clause, mix) -> list[np.ndarray]:
        return list(cands) + ([] if single else [clause, *mix[0], mix[1], mix[2]])

    grids = assemble(flat(o_cands, o_clause, o_mix), old.X, old.Y, X, Y, res,
                     lambda xs, ys, sh: flat(*evaluate(xs, ys, sh)))
    if grids is None:
        return None
    k = len(specs)
    cands = grids[:k]
    if single:  # log_mixture_sum of one grid: the grid itself
        return cands, cands[0], (None, None, None)
    return cands, grids[k], (grids[k + 1:2 * k + 1], grids[2 * k + 1], grids[2 * k + 2])
