"""The benchmark's query records: expected clauses and ground truth (JSON round-trip)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

CATEGORIES = ("metric_direction", "paraphrase_units", "frame_probe", "object_selection", "between", "near",
              "above_below", "multi_clause", "anchor_attribute", "anchor_relation", "ambiguous")
#: Share of the queries per category (the ambiguous probes are scored separately).
WEIGHTS = {"metric_direction": 0.14, "paraphrase_units": 0.12, "frame_probe": 0.12, "object_selection": 0.12,
           "between": 0.07, "near": 0.09, "above_below": 0.05, "multi_clause": 0.08, "anchor_attribute": 0.08,
           "anchor_relation": 0.08, "ambiguous": 0.05}


@dataclass
class ExpectedClause:
    """What the parse must contain. `frame` is checked only when the command cues it;
    `relation` = (predicate, head) expected among the anchor's relational modifiers."""

    predicate: str
    head: str
    head2: str | None = None
    distance_m: float | None = None
    frame: str | None = None
    relation: list[str] | None = None
    attributes: list[str] = field(default_factory=list)
    anchor_id: str | None = None  # ground-truth instance of this clause's anchor (object or room id)


@dataclass
class Query:
    id: str
    seed: int
    category: str
    text: str
    robot_pose: list[float]  # [x, y, yaw] in map
    qtype: str  # object_to_world | object_to_object
    clauses: list[ExpectedClause]
    anchor_id: str | None = None  # the ground-truth instance of the first clause's anchor
    anchor2_id: str | None = None
    goal: list[float] | None = None  # point ground truth (O-W), or the target's center (O-O)
    region: dict | None = None  # region ground truth: {"kind": "band"|"ring", "anchor", "z", ...}
    query_point: list[float] | None = None  # O-O: the metric point the question names
    target_id: str | None = None  # O-O ground-truth object
    target_label: str | None = None
    expect_clarification: bool = False
    frame: str | None = None  # frame the ground truth used
    nav_pose: list[float] | None = None  # reference base pose [x, y, yaw]
    tags: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Query":
        d = dict(d)
        d["clauses"] = [ExpectedClause(**c) for c in d["clauses"]]
        return cls(**d)


def quotas(n: int) -> dict[str, int]:
    """Queries per category for a total of n (largest remainders)."""
    raw = {c: WEIGHTS[c] * n for c in CATEGORIES}
    out = {c: int(v) for c, v in raw.items()}
    for c in sorted(CATEGORIES, key=lambda c: -(raw[c] - out[c]))[: n - sum(out.values())]:
        out[c] += 1
    return out
