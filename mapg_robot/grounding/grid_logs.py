"""Reductions of log-likelihood grids, in log space and float32-friendly (Spatial Agent helpers):
logsumexp over a grid, the log of a mixture of grids, broadcasting, arg-max over a stack."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def logsumexp_all(a: np.ndarray, where: np.ndarray | None = None) -> float:
    """log Σ exp(a) over all (or the `where`) elements; −inf when empty or all −inf."""
    if where is not None:
        a = a[where]
    if a.size == 0:
        return -math.inf
    m = float(a.max())
    if not math.isfinite(m):
        return -math.inf
    e = np.subtract(a, m)
    return m + math.log(float(np.exp(e, out=e).sum()))


def log_mixture(arrs: Sequence[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray] | None, np.ndarray | None]:
    """Element-wise log Σ_o exp(a_o) (−inf safe, faster than logaddexp.reduce).

    Also returns e_o = exp(a_o − m) and the shift m, so responsibilities are e_o / Σ e."""
    out, exps, m, _ = log_mixture_sum(arrs)
    return out, exps, m


def log_mixture_sum(arrs: Sequence[np.ndarray]
                    ) -> tuple[np.ndarray, list[np.ndarray] | None, np.ndarray | None, np.ndarray | None]:
    """`log_mixture` and Σ_o e_o itself (the responsibilities' denominator, summed in order)."""
    if len(arrs) == 1:
        return arrs[0], None, None, None
    m = np.maximum(arrs[0], arrs[1])  # pairwise: maximum.reduce would first stack the grids
    for a in arrs[2:]:
        np.maximum(m, a, out=m)
    if not np.isfinite(m).all():
        m = np.where(np.isfinite(m), m, np.float32(0.0))
    exps = []
    for a in arrs:
        e = np.subtract(a, m)
        exps.append(np.exp(e, out=e))
    acc = exps[0] + exps[1]
    for e in exps[2:]:
        acc += e
    with np.errstate(divide="ignore"):
        out = np.log(acc)
    out += m
    return out, exps, m, acc


def broadcast_full(a: np.ndarray | float, shape: tuple[int, ...]) -> np.ndarray:
    """A read-only broadcast view (no copy, dtype kept)."""
    return np.broadcast_to(a if isinstance(a, np.ndarray) else np.float32(a), shape)


def argmax_stack(arrs: Sequence[np.ndarray]) -> np.ndarray:
    """Element-wise index of the largest of several arrays (faster than argmax over a stack)."""
    best = arrs[0].copy()
    idx = np.zeros(best.shape, np.intp)
    for k, a in enumerate(arrs[1:], start=1):
        better = a > best
        idx[better] = k
        np.maximum(best, a, out=best)
    return idx
