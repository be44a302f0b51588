"""Validation helpers of the scene-graph model: one clear sentence per problem, as SceneGraphError."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError


class SceneGraphError(MapgError, ValueError):
    """An invalid scene graph, node, edge or scene-graph file (a ValueError too)."""


def as_vec(value: Any, n: int, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise SceneGraphError(f"{what} must be {n} numbers, got {value!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise SceneGraphError(f"{what} must be {n} finite numbers, got {np.asarray(value).tolist()!r}")
    return v


def finite(value: Any, what: str) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise SceneGraphError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(f):
        raise SceneGraphError(f"{what} must be finite, got {value!r}")
    return f


def nonneg_int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise SceneGraphError(f"{what} must be a non-negative integer, got {value!r}")
    return int(value)


def normalize_label(label: str) -> str:
    """Canonical label spelling: lower case, single spaces ("Chest_of_drawers" -> "chest of drawers")."""
    return " ".join(str(label).replace("_", " ").lower().split())


def normalized_labels(labels: Any, where: str) -> dict[str, float]:
    if not isinstance(labels, Mapping) or not labels:
        raise SceneGraphError(f"{where} labels must be a non-empty mapping of label to weight, got {labels!r}")
    out: dict[str, float] = {}
    for k, v in labels.items():
        if not isinstance(k, str) or not k:
            raise SceneGraphError(f"{where} has a label that is not a non-empty string: {k!r}")
        w = finite(v, f"{where} weight of label {k!r}")
        if w < 0:
            raise SceneGraphError(f"{where} weight of label {k!r} must not be negative, got {w}")
        out[k] = w
    total = sum(out.values())
    if total <= 0:
        raise SceneGraphError(f"{where} label weights must not all be zero")
    if abs(total - 1.0) > 1e-6:  # already-normalised votes are kept bit-exact (stable files)
        out = {k: w / total for k, w in out.items()}
    return out
