"""Phrasings a parse benchmark found failing (one case per fixed pattern, with variants)."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from tests.test_parse_phrasings import assert_clauses, orch  # noqa: F401  (orch: the shared fixture)

OW, OO = "object_to_world", "object_to_object"
FT, IN, YD = 0.3048, 0.0254, 0.9144


def R(head: str, *attrs: str, rels: tuple = ()) -> tuple:
    return (head, attrs, tuple((p, r if isinstance(r, tuple) else R(r)) for p, r in rels))


def C(pred: str, anchor, d: float | None = None, frame: str = "auto", hedged: bool = False, a2=None) -> tuple:
    a = anchor if isinstance(anchor, tuple) else R(anchor)
    b = None if a2 is None else (a2 if isinstance(a2, tuple) else R(a2))
    return (pred, a, b, d, frame, hedged)


CASES: list[tuple[str, str, list[tuple]]] = [
    # 1. "at a distance of N <unit>" after the predicate's anchor
    ("go to a point to the left of that tv stand at a distance of 4 feet", OW, [C("left_of", "tv stand", 4 * FT)]),
    ("head in front of the cabinet at a distance of 3 feet and stay in the office", OW,
     [C("in_front_of", "cabinet", 3 * FT), C("in", "office")]),
    ("drive to a spot to the front of that piano at a distance of 30 inches!", OW,
     [C("in_front_of", "piano", 30 * IN)]),
    # 2. "due" + compass word; "keep N away from"; "a point one metre away from"
    ("go 36 inches due east of the wardrobe", OW, [C("east_of", "wardrobe", 36 * IN, "absolute")]),
    ("keep nine ft away from the office chair", OW, [C("at_distance", "office chair", 9 * FT)]),
    ("where is a point one metre away from the refrigerator?", OW, [C("at_distance", "refrigerator", 1.0)]),
    # 3. intensifiers before a relational modifier of an anchor
    ("please wait by the lamp over in the living room", OW, [C("near", R("lamp", rels=(("in", "living room"),)))]),
    ("park next to the lamp right by the tv stand", OW, [C("near", R("lamp", rels=(("near", "tv stand"),)))]),
    ("go to the chair just behind the sofa", OW, [C("near", R("chair", rels=(("behind", "sofa"),)))]),
    ("go to the lamp over the table", OW, [C("near", R("lamp", rels=(("above", "table"),)))]),
    # 4. midpoint nouns -> one between clause
    ("take me to the midpoint between the shelf and the dining table", OW, [C("between", "shelf", a2="dining table")]),
    ("go to the middle between the sofa and the tv", OW, [C("between", "sofa", a2="tv")]),
    ("go to the point halfway between the sofa and the tv", OW, [C("between", "sofa", a2="tv")]),
    ("stand right between the sofa and the tv", OW, [C("between", "sofa", a2="tv")]),
    ("stand at the midpoint of the sofa and the tv", OW, [C("between", "sofa", a2="tv")]),
    ("go to the exact midpoint between the fridge and the oven", OW, [C("between", "fridge", a2="oven")]),
    # 5. "what is the location/position ..." asks for a place
    ("what is the location 2000 mm in front of the white bedside table?", OW,
     [C("in_front_of", R("bedside table", "white"), 2.0)]),
    ("what's the position 75 cm above the writing desk?", OW, [C("above", "writing desk", 0.75)]),
    ("what is the location to the right of the toilet?", OW, [C("right_of", "toilet")]),
    ("what is the location of the fridge?", OW, [C("near", "fridge")]),
    ("what is 2 m in front of the bed?", OO, [C("in_front_of", "bed", 2.0)]),
    ("which object is left of the bed?", OO, [C("left_of", "bed")]),
    # 6. "one <unit>" is a distance, not "the ... one"; trailing "be" of "where would ... be"
    ("walk to a point one yard to the front of the shoe rack", OW, [C("in_front_of", "shoe rack", YD)]),
    ("where is the spot one foot behind the chair", OW, [C("behind", "chair", FT)]),
    ("Where would 40 inches on the right side of the beige easy chair be?", OW,
     [C("right_of", R("easy chair", "beige"), 40 * IN)]),
    ("where would 3 metres on the left of the dishwasher be?", OW, [C("left_of", "dishwasher", 3.0)]),
    ("go to the white one near the sofa", OW, [C("near", R("one", "white", rels=(("near", "sofa"),)))]),
    # 7. intrinsic frame cues
    ("go 1 m to the left of the desk from the desk's point of view", OW, [C("left_of", "desk", 1.0, "intrinsic")]),
    ("go 1 m to the left of the desk from its own perspective", OW, [C("left_of", "desk", 1.0, "intrinsic")]),
    ("go 1 m to the left of the desk from its perspective", OW, [C("left_of", "desk", 1.0, "intrinsic")]),
    ("go 1 m to the left of the sofa from the sofa's perspective", OW, [C("left_of", "sofa", 1.0, "intrinsic")]),
    ("from the sofa's perspective, go to its left", OW, [C("left_of", "sofa", None, "intrinsic")]),
    ("from the sofa's point of view, go 1 m to the left", OW, [C("left_of", "sofa", 1.0, "intrinsic")]),
    # 8. "maybe" hedges a distance
    ("would you please get to a point maybe 250 cm left of the bicycle?", OW,
     [C("left_of", "bicycle", 2.5, hedged=True)]),
]


@pytest.mark.parametrize("text,qtype,expected", CASES, ids=[c[0][:60] for c in CASES])
def test_benchmark_phrasing(orch: Orchestrator, text: str, qtype: str, expected: list[tuple]) -> None:
    q = orch.parse(text)
    assert q.type == qtype
    assert_clauses(q, expected)
