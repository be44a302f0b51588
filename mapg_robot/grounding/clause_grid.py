"""One clause of a goal density on a grid of cells (the Spatial Agent's inner loop, density.py).

Each anchor candidate's log: its kernel's components summed, plus its offset log B(o) - log Z_o
(given by the coarse focus, or the candidate normalised over this grid: logsumexp on every `st`-th
cell); the clause's log-mixture over them (`grid_logs.log_mixture_sum`), with the terms a ledger
report and a retry read (the exps, their shift and sum). A kernel's fresh float32 grid is taken
as the candidate's log itself instead of a copy.
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.grounding.component_memo import ComponentMemo
from mapg_robot.grounding.grid_logs import broadcast_full, log_mixture_sum, logsumexp_all
from mapg_robot.grounding.kernels import KernelSpec


def clause_grid(ss: list[KernelSpec], offs: list[float] | None, X: np.ndarray, Y: np.ndarray,
                res: float, shape: tuple[int, int], st: int = 1, memo: ComponentMemo | None = None) -> tuple:
    """One clause on the grid: (candidate logs, mixture, (exps, shift, sum), offsets). `memo`: where
    directional candidates' frame-independent metric grids are taken from and kept (component_memo.py)."""
    cand_logs, nm = [], []
    for k, s in enumerate(ss):
        if memo is not None and s.metric_key() is not None:
            comps = s.evaluate(X, Y, res, memo.metric(s, X, Y, res))
            memo.keep(s, X, Y, res, comps["metric"])
        else:
            comps = s.evaluate(X, Y, res)
        vals = list(comps.values())
        if len(vals) > 1:
            tot = vals[0] + vals[1]
        elif _own_grid(vals[0], shape):  # the kernel's own array (components are made again if asked)
            tot = vals[0]
        else:
            tot = np.array(broadcast_full(vals[0], shape), np.float32)
        for v in vals[2:]:
            tot += v
        if tot.shape != shape:
            tot = np.array(broadcast_full(tot, shape), dtype=np.float32)
        off = 0.0
        if offs is not None:
            off = offs[k]
            tot += np.float32(off)
        elif len(ss) > 1:
            lz = logsumexp_all(tot[::st, ::st]) + 2.0 * math.log(st)
            off = math.log(s.weight) - lz if math.isfinite(lz) else -math.inf
            tot += np.float32(off)
        cand_logs.append(tot)
        nm.append(off)
    clause_log, exps, mshift, esum = log_mixture_sum(cand_logs)
    return cand_logs, clause_log, (exps, mshift, esum), nm


def _own_grid(v, shape: tuple[int, int]) -> bool:
    """A float32 grid of the window's shape that owns its memory (a kernel's fresh result): the
    candidate's log is made in it instead of a copy (no component grid is kept: a plot asking for
    them has them evaluated again, GoalDensity.components)."""
    return isinstance(v, np.ndarray) and v.shape == shape and v.dtype == np.float32 and v.base is None \
        and v.flags.writeable and v.flags.c_contiguous
