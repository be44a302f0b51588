"""A density's whole log-likelihood at a few points in a few numpy rounds (goal refinement).

`PointEvaluator` sums, per clause, the log-mixture of its candidates' kernels; refining a peak
calls it ~5-10 times on 9 stencil points, where numpy's per-call overhead is the cost: one
round per clause for the kernels and ~15 for each clause's mixture. `plan(specs, norms, keep)`
evaluates the kept candidates of *every* clause at once: same-kind candidates of all clauses as
rows of one `point_kernels.Stacked` (a clause's "1.9 m from the sofa" and another's "0.5 m from
the fridge" are one ring round), and the mixtures on a (clauses, candidates, points) block, with
the element-wise operations of `grid_logs.log_mixture` in the same order (maximum pairwise,
non-finite maxima set to 0, exp of the difference, the exps added one after the other, log, plus
the maximum), so every value is bit for bit the per-clause one (tests/test_grounding_speed_points.py).
A clause with fewer candidates than the block is padded with −inf rows: they add exp(−inf) = 0
to its sum and never win its maximum, and a lone candidate a comes back as log(exp(a − a)) + a = a.
Candidates without a stacked form (other kinds, room anchors, tie-breaks) make `plan` return None:
the evaluator then goes clause by clause as before.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mapg_robot.grounding.point_kernels import Stacked, params, stackable


class PointPlan:
    """Callable: x, y (N,) float64 -> (N,) Σ_clauses log Σ_o exp(offset_o + kernel_o(x, y))."""

    def __init__(self, specs: Sequence[Sequence], norms: Sequence[Sequence[float]],
                 keep: Sequence[Sequence[int]]) -> None:
        rows = [(ci, k) for ci, idx in enumerate(keep) for k in idx]
        self.n_rows, self.n_clauses = len(rows), len(keep)
        self.width = max(len(idx) for idx in keep)
        groups: dict[tuple, list[int]] = {}
        for r, (ci, k) in enumerate(rows):
            s = specs[ci][k]
            groups.setdefault((s.kind, s.params.get("distance_from")), []).append(r)
        self.groups = []
        for (kind, mode), idx in groups.items():
            at: slice | np.ndarray = slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[-1] + 1)) \
                else np.array(idx)
            self.groups.append((at, Stacked([specs[rows[r][0]][rows[r][1]] for r in idx], kind, mode), mode))
        # every row's anchor center and yaw, and its offset (R, 1): the shared first steps in one round
        table = np.array([params(specs[ci][k], ("cx", "cy", "c", "s", "ns")) + [float(norms[ci][k])]
                          for ci, k in rows])
        self.cx, self.cy, self.c, self.s, self.ns, self.offsets = (table[:, j:j + 1] for j in range(6))
        self.local = any(mode != "center" for _, _, mode in self.groups)
        w = self.width
        self.pos = None if all(len(idx) == w for idx in keep) else \
            np.array([ci * w + j for ci, idx in enumerate(keep) for j in range(len(idx))])

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        dx = x[None, :] - self.cx  # Stacked.__call__'s first steps, for all rows at once
        dy = y[None, :] - self.cy
        lx, ly = (self.c * dx + self.s * dy, self.ns * dx + self.c * dy) if self.local else (None, None)
        rows = np.empty((self.n_rows, n))
        for at, st, mode in self.groups:
            rows[at] = st.rows(dx[at], dy[at], None if lx is None else lx[at], None if ly is None else ly[at])
        rows += self.offsets  # offset + row, as the evaluator's nm[k] + rows[j]
        c, w = self.n_clauses, self.width
        if self.pos is None:
            block = rows.reshape(c, w, n)
        else:
            block = np.full((c * w, n), -np.inf)
            block[self.pos] = rows
            block = block.reshape(c, w, n)
        total = np.zeros(n)
        if w == 1:
            for ci in range(c):
                total += block[ci, 0]
            return total
        m = np.maximum(block[:, 0], block[:, 1])  # grid_logs.log_mixture_sum, per clause at once
        for j in range(2, w):
            np.maximum(m, block[:, j], out=m)
        if not np.isfinite(m).all():
            m = np.where(np.isfinite(m), m, np.float32(0.0))
        e = np.subtract(block, m[:, None, :])
        np.exp(e, out=e)
        acc = e[:, 0] + e[:, 1]
        for j in range(2, w):
            acc += e[:, j]
        with np.errstate(divide="ignore"):
            out = np.log(acc)
        out += m
        for ci in range(c):
            total += out[ci]
        return total


def plan(specs: Sequence[Sequence], norms: Sequence[Sequence[float]], keep: Sequence[Sequence[int]]
         ) -> PointPlan | None:
    """The one-round form of these clauses' kept candidates, or None when one has no stacked form."""
    if not keep or any(not idx for idx in keep) or \
            not all(stackable(specs[ci][k]) for ci, idx in enumerate(keep) for k in idx):
        return None
    return PointPlan(specs, norms, keep)
