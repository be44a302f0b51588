"""Anchor-pick accuracy of the Grounding Agent on the simulator's ground-truth scene graphs.

Referents are generated from ground truth (design.md section 6) for seeds 7, 1 and 2:
- every object whose label is unique in the scene: "the <label>" (and "the <modifier> <noun>"
  form for labels such as "2 seater sofa" / "L shaped sofa") must pick it;
- every instance of a duplicated label whose colour is unique among its instances:
  "the <colour> <label>" must pick it;
- every instance of a duplicated label next to a uniquely labelled object that is clearly
  closer to it than to the other instances (by 0.25 m): "the <label> near the <other>".
The scene graphs are built in-process from `build_world(seed)` (what `mapg sim --seed N`
writes to its sidecar), so the test needs no generated logs.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from mapg_robot.grounding import relations as rel
from mapg_robot.grounding.clauses import Referent, Relation
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.scenegraph.groundtruth import from_groundtruth
from mapg_robot.scenegraph.model import SceneGraph

SEEDS = (7, 1, 2)
NEAR_MARGIN_M = 0.25


def gt_graph(seed: int) -> SceneGraph:
    from mapg_robot.sim.world import build_world

    w = build_world(seed)
    doc = {"schema": "mapg-sim-gt/1", "seed": seed, "floor_z": w.floor_z,
           "rooms": [{"id": r.id, "label": r.label, "polygon": [list(p) for p in r.polygon()]} for r in w.layout.rooms],
           "objects": [o.gt_dict() for o in w.objects]}
    return from_groundtruth(doc)


def gt_queries(g: SceneGraph) -> list[tuple[Referent, str, str]]:
    """(referent, expected object id, category) generated from the ground truth."""
    objs = list(g.objects.values())
    count = Counter(o.label for o in objs)
    gap = rel.gap_3d(rel.Boxes.from_nodes(objs), rel.Boxes.from_nodes(objs))
    out: list[tuple[Referent, str, str]] = []
    for k, o in enumerate(objs):
        words = o.label.split()
        if count[o.label] == 1:
            out.append((Referent(f"the {o.label}", o.label), o.id, "unique"))
            if len(words) > 1 and (words[0].isdigit() or o.label.lower().startswith("l shaped")):
                out.append((Referent(f"the {o.label}", words[-1], [" ".join(words[:-1])]), o.id, "unique"))
            continue
        inst = [j for j, p in enumerate(objs) if p.label == o.label]
        color = o.attributes.get("color")
        if color and sum(objs[j].attributes.get("color") == color for j in inst) == 1:
            out.append((Referent(f"the {color} {o.label}", o.label, [color]), o.id, "colour"))
        for j in np.argsort(gap[k]):
            a = objs[int(j)]
            if int(j) == k or count[a.label] != 1:
                continue
            if gap[j, k] + NEAR_MARGIN_M < min(gap[j, m] for m in inst if m != k):
                out.append((Referent(f"the {o.label} near the {a.label}", o.label, [],
                                     [Relation("near", Referent(f"the {a.label}", a.label))]), o.id, "near"))
            break
    return out


@pytest.fixture(scope="module")
def results() -> dict[str, list[tuple[str, bool, str]]]:
    agent = GroundingAgent()
    out: dict[str, list[tuple[str, bool, str]]] = {}
    for seed in SEEDS:
        g = gt_graph(seed)
        for r, want, cat in gt_queries(g):
            b = agent.resolve(r, g)
            out.setdefault(cat, []).append((f"seed {seed}: {r.text} -> {b.top} (want {want})", b.top == want, want))
    return out


def test_queries_cover_every_category(results: dict[str, list[tuple[str, bool, str]]]) -> None:
    assert {"unique", "colour", "near"} <= set(results)
    assert sum(len(v) for v in results.values()) >= 120


@pytest.mark.parametrize("category", ["unique", "colour", "near"])
def test_anchor_pick_accuracy(results: dict[str, list[tuple[str, bool, str]]], category: str) -> None:
    rows = results[category]
    wrong = [text for text, ok, _ in rows if not ok]
    accuracy = 1.0 - len(wrong) / len(rows)
    assert accuracy == 1.0, f"{category}: accuracy {accuracy:.3f} on {len(rows)}; wrong: {wrong[:5]}"
