"""Summary statistics shared by the benchmarks and the nodes' reports (numpy only)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def percentile(values: Iterable[float] | np.ndarray, q: float, digits: int | None = None) -> float | None:
    """The q-th percentile (q in 0..100, numpy's linear interpolation) of `values`, None when there
    are none; rounded to `digits` decimals when given."""
    a = np.asarray(values if isinstance(values, np.ndarray) else list(values), dtype=np.float64)
    if a.size == 0:
        return None
    v = float(np.percentile(a, q))
    return v if digits is None else round(v, digits)
