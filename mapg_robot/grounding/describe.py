"""Words of the Verifier's questions: plurals, "a, b or c", a referent's head and phrase, and the
phrases that tell a question's candidates apart ("the brown one", "the one in the kitchen", "the
chair by the desk": label, room, colour, the nearest landmark, in the fewest features that no other
candidate shares).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import combinations

import numpy as np

from mapg_robot.grounding import relations as rel
from mapg_robot.grounding.clauses import Referent
from mapg_robot.scenegraph.model import SceneGraph

GENERIC = {"", "object", "one", "ones", "thing"}


def plural(noun: str) -> str:
    words = noun.split()
    if not words:
        return "objects"
    w = words[-1]
    irregular = {"shelf": "shelves", "person": "people", "knife": "knives", "mouse": "mice", "leaf": "leaves"}
    if w in irregular:
        w = irregular[w]
    elif w.endswith(("s", "x", "z", "ch", "sh")):
        w += "es"
    elif w.endswith("y") and len(w) > 1 and w[-2] not in "aeiou":
        w = w[:-1] + "ies"
    else:
        w += "s"
    return " ".join(words[:-1] + [w])


def or_list(items: Sequence[str]) -> str:
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def head_word(ref: Referent) -> str:
    h = ref.head.strip().lower()
    return "object" if h in GENERIC else h


def phrase(ref: Referent) -> str:
    """The referent as written, with its article ("the bedroom")."""
    t = ref.text.strip()
    return t if t and t.lower() != ref.head.lower() else f"the {head_word(ref)}"


def describe(ids: Sequence[str], graph: SceneGraph, landmark_max_m: float = 2.5) -> list[str]:
    """Phrases that tell the candidates apart: "the brown one", "the one in the kitchen", ..."""
    objs = [graph.objects[i] for i in ids if i in graph.objects]
    if len(objs) != len(ids):  # rooms (or a mix): name them with a landmark inside
        return [_describe_room(i, ids, graph) for i in ids]
    feats: dict[str, list[str | None]] = {
        "label": [o.label for o in objs],
        "room": [graph.rooms[o.room].label if o.room in graph.rooms else None for o in objs],
        "colour": [o.attributes.get("color") or o.attributes.get("colour") for o in objs],
        "landmark": landmarks(ids, graph, landmark_max_m)}
    order = ("label", "room", "colour", "landmark")
    subsets = [c for n in (1, 2, 3) for c in combinations(order, n)]
    out = []
    for k, o in enumerate(objs):  # per candidate: the first feature set that no other candidate shares
        for combo in subsets:
            mine = [feats[f][k] for f in combo]
            if None not in mine and all(any(feats[f][m] != feats[f][k] for f in combo)
                                        for m in range(len(objs)) if m != k):
                out.append(_render(dict(zip(combo, mine))))
                break
        else:
            out.append(f"the one at ({o.center[0]:.1f}, {o.center[1]:.1f})")
    return out

def _render(f: dict[str, str | None]) -> str:
    s = "the " + (f"{f['colour']} " if f.get("colour") else "") + (f.get("label") or "one")
    if f.get("room"):
        s += f" in the {f['room']}"
    if f.get("landmark"):
        s += f" by the {f['landmark']}"
    return s

def landmarks(ids: Sequence[str], graph: SceneGraph, max_m: float = 2.5) -> list[str | None]:
    """Per candidate: the label of a nearby object it is clearly the closest candidate to."""
    cand = [graph.objects[i] for i in ids]
    labels = {o.label for o in cand}
    others = [o for o in graph.objects.values() if o.id not in ids and o.label not in labels]
    if not others:
        return [None] * len(cand)
    gap = rel.gap_xy(rel.Boxes.from_nodes(cand), rel.Boxes.from_nodes(others))  # (C, O)
    lab = np.array([o.label for o in others])
    out: list[str | None] = []
    for k in range(len(cand)):
        pick = None
        for j in np.argsort(gap[k]):
            if gap[k, j] > max_m:
                break
            same = lab == lab[j]
            rivals = [gap[m][same].min() for m in range(len(cand)) if m != k]
            if all(r > gap[k, j] + 0.3 for r in rivals):
                pick = str(lab[j])
                break
        out.append(pick)
    return out

def _describe_room(rid: str, ids: Sequence[str], graph: SceneGraph) -> str:
    room = graph.rooms.get(rid)
    if room is None:
        return f"the one called {rid}"
    mine = {o.label for o in graph.objects.values() if o.room == rid}
    theirs = {o.label for o in graph.objects.values() if o.room in ids and o.room != rid}
    unique = sorted(mine - theirs)
    return f"the {room.label} with the {unique[0]}" if unique else f"the {room.label} ({rid})"
