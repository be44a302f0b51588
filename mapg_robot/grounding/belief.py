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
    exists: float = 1.0  # P(exists | its observation count), existence_probability

    def to_json(self) -> dict[str, Any]:
        return {"label": round(self.label, 4), "tier": self.tier, "attributes": round(self.attributes, 4),
                "relations": round(self.relations, 4), "salience": round(self.salience, 4),
                "logit": round(self.logit, 4), "clip": round(self.clip, 4),
                "attributes_observed": round(self.attributes_observed, 4), "exists": round(self.exists, 4)}


def existence_probability(n: int, expected: float, prior: float = 0.8, false_views: float = 1.5,
                          dispersion: float = 2.0) -> float:
    """P(a mapped node is a real object | it was seen in n frames), where a real object at its place
    would have been seen `expected` times on average.

    Real: n ~ NegBinomial(mean `expected`, shape `dispersion`); spurious track: n ~ Geometric(mean
    `false_views`); both given n >= 1 (the node is in the map). n <= 0 (no count: ground truth,
    Hydra) -> 1. Two real views in a place seen ~18 times: 0.31; 2 of ~60: 0.05; 5 of ~18: 0.95."""
    if n <= 0:
        return 1.0
    m = max(float(expected), 1.0 + 1e-9)
    k = float(dispersion)
    p = k / (k + m)
    log_real = (math.lgamma(n + k) - math.lgamma(k) - math.lgamma(n + 1) + k * math.log(p)
                + n * math.log1p(-p) - math.log1p(-p ** k))
    q = 1.0 - 1.0 / float(false_views)
    log_false = -math.log(float(false_views)) + (n - 1) * math.log(q)
    lo = math.log(prior / (1.0 - prior)) + log_real - log_false
    return 1.0 / (1.0 + math.exp(-lo)) if lo > -700 else 0.0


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
