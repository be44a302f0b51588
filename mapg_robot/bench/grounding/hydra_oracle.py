"""What a Hydra-style export allows at all: is each query's anchor identifiable in principle?

    verdicts = identifiability(scene, "cache/bench_grounding/hydra/s100.hydra.json", queries)
    table = bound_table(queries, verdicts)      # per category: the share of identifiable queries

An oracle that knows each anchor's true fine class asks, for every object anchor of a query, whether
another box of the export could be it. A box is a *confuser* of an anchor named by a phrase ("the
shelf") when it has the anchor's coarse label ("storage") and its noisy axis-aligned box could be
one of the classes the phrase names. Three levels, each adding what the export holds in principle:

- `size`: the box fits the named class's size spread;
- `words`: ... and the query's own words do not exclude it: a "near X" modifier (the box is
  `NEAR_MARGIN_M` farther from X than the anchor is, and X itself is identifiable by size),
  an "in <room>" modifier (the box stands in another room);
- `room`: ... and it stands in a room where the named class is found at all (a washer is not
  in a bedroom): room types follow from the objects in the places' rooms.

Two size spreads: `true` (the simulator catalogue's class size x (1 +- its jitter), the axis-
aligned box at any yaw the class stands at, plus 3 sigma of the export's box noise: what no prior can beat), and `prior`
(what the grounder knows: `data/typical_sizes.json` with the fine posterior's log spread, within
the chi-square 95 % radius). Colours, fronts and synonyms are not in the export, so "the beige
armchair" beside a blue armchair is never identifiable. Room anchors ("stay in the office") count
as identifiable (rooms are segmented from the places). Analysis only: grounding never sees it.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bench.grounding import truth as T
from mapg_robot.bench.grounding.queries import Query
from mapg_robot.bench.grounding.scene import GtObject, GtScene

LEVELS = ("size", "words", "room")
SPREADS = ("true", "prior")
#: a "near X" modifier excludes a box this much farther from X than the anchor
NEAR_MARGIN_M = 0.3
#: chi-square 95 % radius (3 dof) of the prior spread
CHI2_95 = 7.81
#: yaws (deg, modulo 90) a class can stand at: a free object with a front faces the room's centre (any yaw),
#: other free ones stand square with a few degrees of noise, the rest against a wall
_YAWS = {"any": np.radians(np.arange(0.0, 90.5, 1.0)), "square": np.radians(np.arange(0.0, 6.5, 1.0)),
         "wall": np.zeros(1)}


@dataclass(frozen=True)
class Box:
    id: str  # ground-truth id
    coarse: str
    dims: np.ndarray  # (3,) the export's axis-aligned box size


def export_boxes(export: str | Path) -> dict[str, Box]:
    """Ground-truth id -> the export's box, from a `write_hydra` file and the ids file beside it."""
    from mapg_robot.scenegraph.hydra_export import ids_path

    p = Path(export)
    doc = json.loads(p.read_text())
    side = json.loads(ids_path(p).read_text())
    ids, labels = side["ids"], side["labels"]
    out = {}
    for n in doc["nodes"]:
        a = n["attributes"]
        if a.get("type") != "ObjectNodeAttributes" or a.get("name") not in ids:
            continue
        gid = ids[a["name"]]
        out[gid] = Box(gid, labels[gid], np.asarray(a["bounding_box"]["dimensions"], float))
    return out


def named_classes(phrase: str, anchor: GtObject) -> list[str]:
    """Catalogue labels a phrase names (label or synonym), the anchor's own label always among them."""
    from mapg_robot.sim.catalog import CATALOG

    p = phrase.lower().strip()
    out = [c.label for c in CATALOG if p == c.label.lower() or p in (s.lower() for s in c.synonyms)]
    return out if anchor.label in out else [*out, anchor.label]


def fits_true(label: str, dims: np.ndarray, noise_m: float = 0.03) -> bool:
    """Whether an axis-aligned box of size `dims` can be a `label` of the catalogue at some yaw."""
    from mapg_robot.sim.catalog import CATALOG

    cat = next((c for c in CATALOG if c.label == label), None)
    if cat is None:
        return True
    s, j, tol = np.asarray(cat.size, float), cat.size_jitter, 3.0 * noise_m
    lo, hi = s * (1 - j), s * (1 + j)
    if not lo[2] - tol <= dims[2] <= hi[2] + tol:
        return False
    yaws = _YAWS["wall" if cat.placement != "free" else "any" if cat.has_front else "square"]
    ca, sa = np.abs(np.cos(yaws)), np.abs(np.sin(yaws))
    for a, b in ((0, 1), (1, 0)):  # which AABB axis the object's x lies along
        xlo, xhi = ca * lo[0] + sa * lo[1], ca * hi[0] + sa * hi[1]
        ylo, yhi = sa * lo[0] + ca * lo[1], sa * hi[0] + ca * hi[1]
        ok = (xlo - tol <= dims[a]) & (dims[a] <= xhi + tol) & (ylo - tol <= dims[b]) & (dims[b] <= yhi + tol)
        if ok.any():
            return True
    return False


def fits_prior(label: str, dims: np.ndarray) -> bool:
    """Whether a box is within the grounder's size prior for `label` (chi-square 95 %; no prior: True)."""
    from mapg_robot.grounding import fine_posterior, size_prior

    typ = size_prior.typical_size(label)
    if typ is None:
        return True
    s = np.maximum(dims, 0.02)
    obs = np.array([s[2], max(s[0], s[1]), min(s[0], s[1])])
    z = np.log(obs / np.asarray(typ)) / fine_posterior.SIGMA_LOG
    return float((z * z).sum()) <= CHI2_95


def _rooms_of(label: str) -> set[str]:
    from mapg_robot.sim.catalog import CATALOG

    cat = next((c for c in CATALOG if c.label == label), None)
    return set(cat.rooms) if cat is not None else set()


class _Oracle:
    def __init__(self, scene: GtScene, boxes: dict[str, Box]) -> None:
        self.s, self.boxes = scene, boxes

    def confusers(self, phrase: str, anchor: GtObject, spread: str) -> list[GtObject]:
        """Boxes of the anchor's coarse label whose size fits a class the phrase names."""
        box = self.boxes.get(anchor.id)
        if box is None:
            return []
        classes = named_classes(phrase, anchor)
        fits = fits_true if spread == "true" else fits_prior
        return [o for o in self.s.objects if o.id != anchor.id and o.id in self.boxes
                and self.boxes[o.id].coarse == box.coarse and any(fits(c, self.boxes[o.id].dims) for c in classes)]

    def excluded_by_words(self, o: GtObject, anchor: GtObject, relation: Sequence[str] | None, spread: str) -> bool:
        if not relation:
            return False
        pred, name = relation[0], relation[1]
        if pred == "in":
            return o.room != anchor.room
        refs = [r for r in self.s.matching(name) if r.id != anchor.id]
        if not refs:
            return False
        ref = min(refs, key=lambda r: T.gap(anchor, r))
        if self.confusers(name, ref, spread):
            return False  # "near the bin" says nothing when the bin itself cannot be told apart
        return T.gap(o, ref) >= T.gap(anchor, ref) + NEAR_MARGIN_M

    def excluded_by_room(self, o: GtObject, phrase: str, anchor: GtObject) -> bool:
        room = self.s.room(o.room)
        if room is None:
            return False
        homes = set().union(*(_rooms_of(c) for c in named_classes(phrase, anchor)))
        return bool(homes) and room.label not in homes

    def verdict(self, phrase: str, anchor: GtObject, relation: Sequence[str] | None, spread: str) -> dict[str, Any]:
        """{level: identifiable} for one anchor, and the confusers left at each level."""
        left = self.confusers(phrase, anchor, spread)
        out: dict[str, Any] = {"size": not left, "left": {"size": [o.id for o in left]}}
        left = [o for o in left if not self.excluded_by_words(o, anchor, relation, spread)]
        out["words"], out["left"]["words"] = not left, [o.id for o in left]
        left = [o for o in left if not self.excluded_by_room(o, phrase, anchor)]
        out["room"], out["left"]["room"] = not left, [o.id for o in left]
        return out


def _anchors(q: Query, scene: GtScene) -> list[tuple[str, GtObject, list[str] | None]]:
    ids = {o.id for o in scene.objects}
    out = []
    for c in q.clauses:
        if c.anchor_id in ids:
            out.append((c.head, scene.object(c.anchor_id), c.relation))
        if c.head2 and q.anchor2_id in ids:
            out.append((c.head2, scene.object(q.anchor2_id), None))
    return out


def identifiability(scene: GtScene, export: str | Path, queries: Sequence[Query]) -> dict[str, dict[str, Any]]:
    """Query id -> {"<spread>": {level: every object anchor identifiable}, "anchors": per-anchor detail}
    for the scene's non-probe queries (see the module docstring)."""
    oracle = _Oracle(scene, export_boxes(export))
    out: dict[str, dict[str, Any]] = {}
    for q in queries:
        if q.seed != scene.seed or q.expect_clarification:
            continue
        rec: dict[str, Any] = {"anchors": []}
        anchors = _anchors(q, scene)
        for spread in SPREADS:
            vs = [oracle.verdict(ph, a, rel, spread) for ph, a, rel in anchors]
            rec[spread] = {lv: all(v[lv] for v in vs) for lv in LEVELS}
            if spread == "true":
                rec["anchors"] = [{"phrase": ph, "id": a.id, "left": v["left"]} for (ph, a, _), v in zip(anchors, vs)]
        out[q.id] = rec
    return out


def bound_table(queries: Sequence[Query], verdicts: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per category and overall: n and the share of queries identifiable at each spread and level."""
    by: dict[str, list[dict]] = defaultdict(list)
    for q in queries:
        if q.id in verdicts:
            by[q.category].append(verdicts[q.id])
            by["overall"].append(verdicts[q.id])

    def share(vs: list[dict], spread: str, lv: str) -> float:
        return round(sum(v[spread][lv] for v in vs) / len(vs), 4) if vs else math.nan

    return {cat: {"n": len(vs), **{f"{sp}_{lv}": share(vs, sp, lv) for sp in SPREADS for lv in LEVELS}}
            for cat, vs in by.items()}
