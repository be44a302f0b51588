"""OMPL glue for `motion.planner`: the SE(2) state space, a Python motion validator, state
pools and path conversion. Imports OMPL lazily (inside functions) so importing is cheap.

Poses are (x, y, yaw) in the `map` frame (m, rad).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from typing import Any

import numpy as np


def se2_space(kind: str, diff_space: str, turning_radius_m: float, bounds: tuple[float, float, float, float]) -> Any:
    """The OMPL state space of a base, bounded to (xmin, xmax, ymin, ymax): Reeds-Shepp / Dubins
    curves for kind 'diff', else SE(2) with the SO(2) weight 0 (a disc footprint makes yaw free,
    so distance is planar length)."""
    from ompl import base as ob

    if kind == "diff":
        space = (ob.DubinsStateSpace(turning_radius_m) if diff_space == "dubins"
                 else ob.ReedsSheppStateSpace(turning_radius_m))
    else:
        space = ob.SE2StateSpace()
        space.setSubspaceWeight(1, 0.0)
    xmin, xmax, ymin, ymax = bounds
    b = ob.RealVectorBounds(2)
    b.setLow(0, xmin)
    b.setHigh(0, xmax)
    b.setLow(1, ymin)
    b.setHigh(1, ymax)
    space.setBounds(b)
    return space


_VALIDATOR_CLASS: Any = None
_POOL = threading.local()


def endpoint_states(space: Any) -> tuple[Any, Any]:
    """Two reusable states of the space's type for start and goal (SimpleSetup copies them).

    The bindings' allocState hands out states Python does not free, so a pair per thread and
    space type is kept instead of leaking two per plan."""
    pool = getattr(_POOL, "states", None)
    if pool is None:
        pool = _POOL.states = {}
    key = type(space).__name__
    if key not in pool:
        pool[key] = (space.allocState(), space.allocState())
    return pool[key]


def segment_validator_class() -> Any:
    """An ob.MotionValidator subclass (defined once, after OMPL is imported) calling `check(x1, y1, x2, y2)`."""
    global _VALIDATOR_CLASS
    if _VALIDATOR_CLASS is None:
        from ompl import base as ob

        class SegmentValidator(ob.MotionValidator):
            def __init__(self, si: Any, check: Any):
                super().__init__(si)
                self._check = check

            def checkMotion(self, s1: Any, s2: Any) -> bool:  # noqa: N802 (OMPL's name)
                return self._check(s1.getX(), s1.getY(), s2.getX(), s2.getY())

        _VALIDATOR_CLASS = SegmentValidator
    return _VALIDATOR_CLASS


def densify(og: Any, si: Any, states: Sequence[Any], step_m: float) -> np.ndarray:
    """(N, 3) poses along the space's own interpolation between consecutive states, <= step_m apart.

    The state-space distance is the planar length (SE(2) with yaw weight 0) or the curve length
    (Reeds-Shepp / Dubins), both >= the chord, so equal fractions keep chords <= step_m. Each
    segment is an og.PathGeometric, which owns (and frees) the states it interpolates."""
    out = [np.array([[states[0].getX(), states[0].getY(), states[0].getYaw()]])]
    for a, b in zip(states[:-1], states[1:]):
        seg = og.PathGeometric(si, a, b)
        seg.interpolate(max(int(math.ceil(si.distance(a, b) / step_m - 1e-9)), 1) + 1)
        out.append(states_xyyaw(seg)[1:])
    return np.vstack(out)


def states_xyyaw(path: Any) -> np.ndarray:
    """(N, 3) x, y, yaw of an og.PathGeometric's SE(2) states."""
    return np.array([(s.getX(), s.getY(), s.getYaw()) for s in path.getStates()], dtype=np.float64).reshape(-1, 3)
