"""Kernel grids kept between the attempts of a command (density.py, coarse stage).

A corrective retry changes one clause (its frame, its anchor hypothesis) or the sigmas; the
coarse composition that focuses the window is over the same cells for every attempt, so the
unchanged clauses' candidate grids are looked up instead of evaluated again. The key is
everything `KernelSpec.evaluate` reads (kind, predicate, the anchors' geometry, the frame's
direction, goal height, parameters, tie-break) and the grid itself (its cell centres and size);
a spec whose parameters cannot be keyed is simply not cached. Entries are read-only.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

#: Grids kept (coarse windows are a few thousand cells: ≈ 20-40 kB each).
MAX_ENTRIES = 64

_lock = threading.Lock()
_grids: OrderedDict[tuple, np.ndarray] = OrderedDict()


def _v(v: Any) -> Any:
    return v.tobytes() if isinstance(v, np.ndarray) else v


def spec_key(s: Any) -> tuple | None:
    """A hashable key of what the spec's kernel depends on; None when a parameter is not hashable."""
    a, a2 = s.anchor, s.anchor2
    key = (s.kind, s.predicate, a.kind, _v(a.center), _v(a.size), float(a.yaw), _v(np.asarray(a.polygon)),
           None if a2 is None else (a2.kind, _v(a2.center), _v(a2.size), float(a2.yaw)),
           _v(np.asarray(s.frame.direction, float)), float(s.z),
           tuple(sorted((k, _v(v)) for k, v in s.params.items())),
           None if s.tiebreak is None else tuple(_v(np.asarray(v)) if isinstance(v, (np.ndarray, list, tuple)) else v
                                                 for v in s.tiebreak))
    try:
        hash(key)
    except TypeError:
        return None
    return key


def grid(s: Any, X: np.ndarray, Y: np.ndarray, res: float, compute: Callable[[], np.ndarray]) -> np.ndarray:
    """The spec's summed log-likelihood grid on (X, Y): cached, or `compute()`d and kept (a copy is returned)."""
    k = spec_key(s)
    if k is None:
        return compute()
    key = (k, X.tobytes(), Y.tobytes(), X.shape, Y.shape, float(res))
    with _lock:
        hit = _grids.get(key)
        if hit is not None:
            _grids.move_to_end(key)
            return hit.copy()
    out = compute()
    kept = out.copy()
    kept.setflags(write=False)
    with _lock:
        _grids[key] = kept
        while len(_grids) > MAX_ENTRIES:
            _grids.popitem(last=False)
    return out


def clear() -> None:
    with _lock:
        _grids.clear()
