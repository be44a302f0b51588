"""The shared memory ledger of one grounding (MAPG paper, Methodology): every step, returned with the result.

    ledger = Ledger("go two meters to the right of the fridge")
    with ledger.stage("parse"):
        ...
    ledger.set("parse", {...}); ledger.add_retry("other_frame", "direction off by 48 deg", {...})
    ledger.to_json()   # plain JSON values only (numpy scalars/arrays converted, NaN/inf -> null)

Sections (all optional until filled): `source` (the map), `parse` (clauses, backend, fallback),
`beliefs` (per referent key, e.g. "clauses[0].anchor", with the per-candidate breakdown),
`spatial` (grid, free mass, per-clause kernel parameters and frames), `goal_selection`,
`objects` (object-to-object ranking), `attempts` (each density tried), `retries` (kind, reason,
outcome), `checks` (the Verifier's), `decision`, `timings_ms` (per stage and total).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def jsonable(value: Any, decimals: int = 6) -> Any:
    """A JSON-serialisable copy: numpy -> Python, tuples -> lists, NaN/inf -> None, floats rounded."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return round(v, decimals) if math.isfinite(v) else None
    if isinstance(value, np.ndarray):
        return [jsonable(v, decimals) for v in value.tolist()]
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, decimals) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [jsonable(v, decimals) for v in value]
    if hasattr(value, "to_json"):
        return jsonable(value.to_json(), decimals)
    return str(value)


@dataclass
class Retry:
    kind: str  # "next_anchor" | "other_frame" | "wider_sigma" | "next_waypoint"
    reason: str
    params: dict[str, Any] = field(default_factory=dict)
    outcome: str = "pending"  # "accepted" | "rejected: ..." | "failed: ..."

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "reason": self.reason, "params": jsonable(self.params), "outcome": self.outcome}


class Ledger:
    """Append-only record of a grounding; cheap (dicts), filled by the Grounder and the Verifier."""

    def __init__(self, query: str = "") -> None:
        self.query = query
        self.sections: dict[str, Any] = {}
        self.retries: list[Retry] = []
        self.notes: list[str] = []
        self.timings_ms: dict[str, float] = {}
        self._t0 = time.perf_counter()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time a stage (accumulates when a stage runs again, e.g. in a retry)."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings_ms[name] = self.timings_ms.get(name, 0.0) + 1e3 * (time.perf_counter() - t0)

    def set(self, section: str, data: Any) -> None:
        self.sections[section] = data

    def append(self, section: str, item: Any) -> None:
        self.sections.setdefault(section, []).append(item)

    def note(self, text: str) -> None:
        if text not in self.notes:
            self.notes.append(text)

    def add_retry(self, kind: str, reason: str, params: Mapping[str, Any] | None = None) -> Retry:
        r = Retry(kind, reason, dict(params or {}))
        self.retries.append(r)
        return r

    def finish(self) -> None:
        self.timings_ms["total"] = 1e3 * (time.perf_counter() - self._t0)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"query": self.query}
        out.update({k: jsonable(v) for k, v in self.sections.items()})
        out["retries"] = [r.to_json() for r in self.retries]
        out["notes"] = list(self.notes)
        out["timings_ms"] = {k: round(v, 3) for k, v in self.timings_ms.items()}
        return out
