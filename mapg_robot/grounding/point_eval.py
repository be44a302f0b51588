"""The composed log-likelihood of a goal density at arbitrary map points (sub-cell goal refinement).

`PointEvaluator(specs, norms, l_all, ...)(points)` is the density's exact, unmasked log-likelihood:
per clause the belief-weighted mixture of its candidates' kernels (each with its grid normaliser),
clauses added, minus the grid's log-normaliser. Refining a peak calls it ~10 times on a 3x3
stencil, and each call pays a Python round per anchor candidate, so `near(xy)` returns the same
function restricted, around xy, to the candidates that matter there: a candidate whose grid log
is more than DROP_NATS below its clause's mixture on every cell of the (2 NEAR_CELLS + 1)^2 block
around xy contributes < e^-DROP_NATS of the mixture, below float64 resolution, so dropping it
leaves the values unchanged. Points outside the block (and clauses with kernels that are -inf off
a footprint, "on" / "inside", whose grid and point forms differ at the edge) use every candidate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from mapg_robot.grounding.grid_logs import broadcast_full, log_mixture
from mapg_robot.grounding.point_kernels import prepare
from mapg_robot.grounding.point_plan import plan

#: A candidate this far (nats) below its clause's mixture on the whole block is left out near it.
DROP_NATS = 100.0
#: Half-size (cells) of the block around the refined point on which candidates are judged.
NEAR_CELLS = 4
#: Kernel kinds that are finite and smooth everywhere (the grid judges their points).
SMOOTH_KINDS = frozenset({"dirmetric", "vertical", "near", "ring", "between", "extremal", "region"})
_UNSET = object()


class PointEvaluator:
    """Callable: (N, 2|3) map points -> (N,) log-likelihood (see the module docstring)."""

    def __init__(self, specs: Sequence[Sequence], norms: Sequence[Sequence[float]], l_all: float,
                 cand_grids: Sequence[Sequence[np.ndarray]], clause_grids: Sequence[np.ndarray],
                 origin: tuple[float, float], resolution: float) -> None:
        self.specs, self.norms, self.l_all = specs, norms, l_all
        self.cand_grids, self.clause_grids = cand_grids, clause_grids
        self.origin, self.resolution = origin, resolution
        self.refined: dict[tuple[float, float], np.ndarray] = {}  # goals._refine's results by start point
        self._stacked: dict[tuple, object] = {}  # point_kernels.Stacked (or None) per (clause, candidates)
        self._plans: dict[tuple | None, object] = {}  # point_plan.PointPlan (or None) per kept candidates

    def __call__(self, points: np.ndarray, keep: Sequence[Sequence[int]] | None = None) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points, dtype=float))
        key = None if keep is None else tuple(tuple(k) for k in keep)
        pl = self._plans.get(key, _UNSET)
        if pl is _UNSET:  # every clause in one round where all candidates have a stacked form (point_plan.py)
            kept = [range(len(ss)) for ss in self.specs] if keep is None else keep
            pl = self._plans[key] = plan(self.specs, self.norms, [list(k) for k in kept])
        if pl is not None:
            return pl(p[:, 0], p[:, 1]) - self.l_all
        n = (len(p),)
        total = np.zeros(len(p))
        for ci, (ss, nm) in enumerate(zip(self.specs, self.norms)):
            idx = tuple(range(len(ss))) if keep is None else tuple(keep[ci])
            st = self._stacked.get((ci, idx), _UNSET)
            if st is _UNSET:  # the candidates' parameter columns, made once per density and candidate set
                st = self._stacked[(ci, idx)] = prepare([ss[k] for k in idx])
            rows = None if st is None else st(p[:, 0], p[:, 1])
            if rows is not None:  # same-kind candidates in one numpy round, the same values (point_kernels.py)
                total += log_mixture([nm[k] + rows[j] for j, k in enumerate(idx)])[0]
                continue
            logs = []
            for k in idx:
                acc: np.ndarray | int = 0  # components summed as before, without a broadcast view per term
                for v in ss[k].evaluate(p[:, 0], p[:, 1]).values():
                    acc = acc + (v if isinstance(v, np.ndarray) else np.float32(v))
                logs.append(nm[k] + broadcast_full(acc, n))
            total += log_mixture(logs)[0]
        return total - self.l_all

    def near(self, xy: Sequence[float], cells: int = NEAR_CELLS) -> Callable[[np.ndarray], np.ndarray]:
        """This function restricted, within `cells` cells of xy, to the candidates that matter there."""
        res, (ox, oy) = self.resolution, self.origin
        h, w = self.clause_grids[0].shape
        r, c = int(math.floor((xy[1] - oy) / res)), int(math.floor((xy[0] - ox) / res))
        if not (0 <= r < h and 0 <= c < w):
            return self
        r0, r1, c0, c1 = max(r - cells, 0), min(r + cells + 1, h), max(c - cells, 0), min(c + cells + 1, w)
        keep, pruned = [], False
        for ss, grids, cl in zip(self.specs, self.cand_grids, self.clause_grids):
            ks = list(range(len(ss)))
            block = cl[r0:r1, c0:c1]
            if len(ss) > 1 and all(s.kind in SMOOTH_KINDS for s in ss) and np.isfinite(block).all():
                ks = [k for k, g in enumerate(grids) if float((g[r0:r1, c0:c1] - block).max()) >= -DROP_NATS]
                ks = ks or list(range(len(ss)))
            pruned |= len(ks) < len(ss)
            keep.append(ks)
        if not pruned:
            return self
        x0, x1, y0, y1 = ox + c0 * res, ox + c1 * res, oy + r0 * res, oy + r1 * res

        def local(points: np.ndarray) -> np.ndarray:
            p = np.atleast_2d(np.asarray(points, dtype=float))
            inside = True
            if len(p):  # NaN in the bounds: outside, as the element-wise test says
                lo, hi = p.min(axis=0), p.max(axis=0)
                inside = bool(lo[0] >= x0 and hi[0] <= x1 and lo[1] >= y0 and hi[1] <= y1)
            return self(p, keep if inside else None)

        return local
