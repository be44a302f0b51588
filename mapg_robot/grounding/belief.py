"""B(o): the Grounding Agent's belief over scene-graph objects (or rooms) for one referent, and its parts."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mapg_robot.grounding.clauses import Referent


@dataclass
class CandidateScore:
    label: float
    tier: str
    attributes: float = 1.0
    relations: float = 1.0
    salience: float = 1.0
    logit: float = 0.0
    clip: float = 0.0  # the image-text logit (0 without an embedder)
    attributes_observed: float = 1.0  # the attribute factor over what the map knows of this node

    def to_json(self) -> dict[str, Any]:
        return {"label": round(self.label, 4), "tier": self.tier, "attributes": round(self.attributes, 4),
                "relations": round(self.relations, 4), "salience": round(self.salience, 4),
                "logit": round(self.logit, 4), "clip": round(self.clip, 4),
                "attributes_observed": round(self.attributes_observed, 4)}


@dataclass
class RelationResult:
    predicate: str
    frame: str | None
    anchor: "Belief | None"  # None for a selector ("on the right") or an unsupported predicate
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"predicate": self.predicate, "frame": self.frame, "note": self.note,
                "anchor": self.anchor.to_json() if self.anchor is not None else None}


@dataclass
class Belief:
    """B(o) for one referent. `candidates` sum to 1 (unless absent), best first."""

    referent: Referent
    kind: str = "object"  # "object" | "room"
    candidates: list[tuple[str, float]] = field(default_factory=list)
    entropy: float = 0.0  # nats, over the full distribution
    margin: float = 0.0  # p1 - p2 (p1 when there is one candidate)
    breakdown: dict[str, CandidateScore] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    absent: bool = False
    near_misses: list[tuple[str, str, float]] = field(default_factory=list)  # (id, label, label score)
    relations: list[RelationResult] = field(default_factory=list)
    labels: dict[str, str] = field(default_factory=dict)  # candidate id -> its label
    considered: int = 0  # plausible candidates the distribution was over (>= len(candidates))
    unobserved: list[str] = field(default_factory=list)  # attributes the map knows for no candidate

    @property
    def top(self) -> str | None:
        return self.candidates[0][0] if self.candidates else None

    @property
    def top_prob(self) -> float:
        return self.candidates[0][1] if self.candidates else 0.0

    def prob(self, node_id: str) -> float:
        return dict(self.candidates).get(node_id, 0.0)

    @property
    def normalized_entropy(self) -> float:
        """Entropy / log(number of plausible candidates), in [0, 1]."""
        return self.entropy / math.log(self.considered) if self.considered > 1 else 0.0

    def to_json(self) -> dict[str, Any]:
        return {"referent": self.referent.to_json(), "kind": self.kind, "absent": self.absent,
                "candidates": [[i, round(p, 6)] for i, p in self.candidates],
                "labels": dict(self.labels), "entropy": round(self.entropy, 4), "margin": round(self.margin, 4),
                "considered": self.considered,
                "breakdown": {i: s.to_json() for i, s in self.breakdown.items()},
                "near_misses": [[i, lab, round(s, 4)] for i, lab, s in self.near_misses],
                "relations": [r.to_json() for r in self.relations], "notes": list(self.notes),
                "unobserved": list(self.unobserved)}
