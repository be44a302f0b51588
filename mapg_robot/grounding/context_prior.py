"""Context for the fine-label posterior: what stands next to a box says what it is.

Furniture comes in arrangements: a nightstand stands beside a bed, an office chair at a desk, a
coffee table before a sofa, bar stools at a counter. A broad label ("storage", "table") with a
box size often leaves two or three fine classes close (a dresser and a cabinet, a desk and a
dining table); a neighbour that is probably one of a class's usual companions is evidence for it.
For fine class f of a node and its neighbours n (gap between the footprints <= NEAR_M):

    context(f) = 1 + (BOOST - 1) · max_n P(n is a companion of f)

with P(n is a companion) from the neighbour's own label, or its fine-label posterior when the
label is broad. `COMPANIONS` is common knowledge of indoor arrangements, not taken from any scene;
a class without companions gets factor 1. The factor multiplies the size posterior
(fine_posterior.posterior) before it is normalised.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache

import numpy as np

from mapg_robot.grounding import lexical

#: gap between two footprints (m) within which one is the other's neighbour
NEAR_M = 0.8
#: likelihood ratio of a class when one of its usual companions certainly stands next to it
BOOST = 3.0

COMPANIONS: dict[str, tuple[str, ...]] = {
    "nightstand": ("bed",), "bedside table": ("bed",),
    "desk": ("office chair",), "office chair": ("desk",),
    "coffee table": ("sofa", "2 seater sofa", "3 seater sofa", "l shaped sofa", "couch", "armchair"),
    "dining table": ("chair", "dining chair"), "dining chair": ("dining table",),
    "bar stool": ("counter", "kitchen island"), "kitchen island": ("bar stool",),
    "tv stand": ("tv", "television"), "dishwasher": ("counter", "sink"), "oven": ("counter",),
    "stove": ("counter",), "microwave": ("counter",), "toilet": ("sink", "bathtub", "shower"),
    "shoe rack": ("door",), "coat rack": ("door",),
}


#: the room kinds a class usually stands in (common knowledge; a class not listed gets no room factor)
ROOM_CLASSES: dict[str, frozenset[str]] = {
    "kitchen": frozenset({"fridge", "refrigerator", "oven", "stove", "microwave", "dishwasher", "counter",
                          "kitchen island", "bar stool", "freezer", "toaster", "coffee machine", "dining table",
                          "sink"}),
    "dining room": frozenset({"dining table", "dining chair", "sideboard"}),
    "bathroom": frozenset({"toilet", "bathtub", "shower", "sink", "washing machine", "dryer"}),
    "laundry room": frozenset({"washing machine", "dryer"}),
    "bedroom": frozenset({"bed", "nightstand", "bedside table", "wardrobe", "closet", "dresser", "crib"}),
    "living room": frozenset({"sofa", "couch", "2 seater sofa", "3 seater sofa", "l shaped sofa", "armchair", "tv",
                              "tv stand", "coffee table", "piano"}),
    "office": frozenset({"desk", "office chair", "bookshelf", "filing cabinet", "printer", "monitor"}),
    "hallway": frozenset({"shoe rack", "coat rack"}),
}
#: likelihood ratio of a class in a room of a kind it usually stands in, against a room of another kind
ROOM_BOOST = 2.0


def room_factors(names: Sequence[str], room: str | None) -> np.ndarray:
    """(M,) factor of each fine class for a box in a room labelled `room` (None / unnamed: all 1). Only
    classes the table places somewhere are weighed: in their kind of room ROOM_BOOST, elsewhere 1."""
    out = np.ones(len(names))
    key = lexical.room_label(room) if room else None
    kinds = ROOM_CLASSES.get(key or "", None)
    if not kinds:
        return out
    for k, f in enumerate(names):
        if f in kinds:
            out[k] = ROOM_BOOST
    return out


def footprint_gaps(center: np.ndarray, size: np.ndarray, centers: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """(N,) gap (m) between one axis-aligned footprint and each of N others (0 when they touch or overlap)."""
    d = np.abs(np.asarray(centers, float)[:, :2] - np.asarray(center, float)[None, :2])
    half = 0.5 * (np.asarray(sizes, float)[:, :2] + np.asarray(size, float)[None, :2])
    return np.linalg.norm(np.maximum(d - half, 0.0), axis=1)


def companion_factors(names: Sequence[str], neighbours: Sequence[Callable[[str], float]]) -> np.ndarray:
    """(M,) context factor of each fine class in `names`; `neighbours`: for each neighbour, P(it is a class)."""
    out = np.ones(len(names))
    if not neighbours:
        return out
    for k, f in enumerate(names):
        comp = COMPANIONS.get(f)
        if not comp:
            continue
        p = max(min(1.0, sum(prob(c) for c in comp)) for prob in neighbours)
        out[k] = 1.0 + (BOOST - 1.0) * p
    return out


def label_probability(label: str, post: dict[str, float]) -> Callable[[str], float]:
    """P(a node is class c): its fine-label posterior when it has one, else 1 for its own label's class."""
    if post:
        return lambda c: post.get(c, 0.0)
    lab = lexical.normalize(label)
    return lambda c: _names(c, lab)


@lru_cache(maxsize=8192)
def _names(cls: str, label: str) -> float:
    return 1.0 if lexical.label_match(cls, label).tier in ("exact", "lemma", "synonym") else 0.0
