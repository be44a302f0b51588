"""The embedded Orchestrator on commands and questions as people say and type them: every phrasing
with its exact clauses (predicate, anchor head/attributes/relations, anchor2, distance, frame, hedged)
and query type. The texts are also the parse benchmark's corpus (orchestrator/corpus.py)."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.corpus import PHRASINGS

OW, OO = "object_to_world", "object_to_object"
FT, IN, YD = 0.3048, 0.0254, 0.9144


def R(head: str, *attrs: str, rels: tuple = ()) -> tuple:
    return (head, attrs, tuple((p, r if isinstance(r, tuple) else R(r)) for p, r in rels))


V = R("viewer")


def C(pred: str, anchor, d: float | None = None, frame: str = "auto", hedged: bool = False, a2=None) -> tuple:
    a = anchor if isinstance(anchor, tuple) else R(anchor)
    b = None if a2 is None else (a2 if isinstance(a2, tuple) else R(a2))
    return (pred, a, b, d, frame, hedged)


CASES: list[tuple[str, str, list[tuple]]] = [
    # --- the and the brief's phrasings
    ("go two meters to the right of the fridge", OW, [C("right_of", "fridge", 2.0)]),
    ("where is 1.5 m in front of the L shaped sofa?", OW, [C("in_front_of", R("sofa", "l shaped"), 1.5)]),
    ("take me to about half a meter behind the purple armchair", OW,
     [C("behind", R("armchair", "purple"), 0.5, hedged=True)]),
    ("move 3 feet left of the tv from my view", OW, [C("left_of", "tv", 3 * FT, "relative")]),
    ("where is 1 meter to the right of the trash can close to the bicycle?", OW,
     [C("right_of", R("trash can", rels=(("near", "bicycle"),)), 1.0)]),
    ("between the bathtub and the toilet", OW, [C("between", "bathtub", a2="toilet")]),
    ("place the cup near the sink and to the left of the microwave", OW, [C("near", "sink"), C("left_of", "microwave")]),
    ("what object is approximately 2 meters in front of the bed?", OO, [C("in_front_of", "bed", 2.0, hedged=True)]),
    ("2 m from the tv towards the kitchen", OW, [C("towards", "tv", 2.0, a2="kitchen")]),
    ("navigate to the chair next to the door", OW, [C("near", R("chair", rels=(("near", "door"),)))]),
    ("go to the fridge in the kitchen", OW, [C("near", R("fridge", rels=(("in", "kitchen"),)))]),
    ("stand 50cm behind the desk", OW, [C("behind", "desk", 0.5)]),
    ("1.5m left of the bar stool on the right", OW, [C("left_of", R("bar stool", rels=(("right_of", V),)), 1.5)]),
    ("what's above the sink?", OO, [C("above", "sink")]),
    ("which object is to the left of the oven", OO, [C("left_of", "oven")]),
    ("go 2 meters north of the bed", OW, [C("north_of", "bed", 2.0, "absolute")]),
    ("a couple of meters in front of the couch", OW, [C("in_front_of", "couch", 2.0, hedged=True)]),
    ("go to the left of the sofa, about 1 m", OW, [C("left_of", "sofa", 1.0, hedged=True)]),
    ("take me 2 m to the sofa's left", OW, [C("left_of", "sofa", 2.0, "intrinsic")]),
    ("Go 2M right of teh fridge", OW, [C("right_of", "fridge", 2.0)]),
    # --- casing, politeness, typos, spellings
    ("GO TO THE LEFT OF THE TV", OW, [C("left_of", "tv")]),
    ("go to the left of the T.V.", OW, [C("left_of", "tv")]),
    ("go near the television", OW, [C("near", "television")]),
    ("could you please go 1 meter behind the dining table", OW, [C("behind", "dining table", 1.0)]),
    ("hey robot, move two feet to the right of the coffee table", OW, [C("right_of", "coffee table", 2 * FT)]),
    ("please navigate to the washing machine", OW, [C("near", "washing machine")]),
    ("robot, go to the tv stand", OW, [C("near", "tv stand")]),
    ("i want you to stand next to the bar stool", OW, [C("near", "bar stool")]),
    ("can you take me to the bathroom please", OW, [C("in", "bathroom")]),
    ("i'd like to go 1 m left of the piano", OW, [C("left_of", "piano", 1.0)]),
    ("could you move to about 2 meters to the right of the door?", OW, [C("right_of", "door", 2.0, hedged=True)]),
    ("go 2 m rigth of the fridge", OW, [C("right_of", "fridge", 2.0)]),
    ("go 1 m in fornt of the sofa", OW, [C("in_front_of", "sofa", 1.0)]),
    ("go nxt to the bed", OW, [C("near", "bed")]),
    ("go behnd the couch", OW, [C("behind", "couch")]),
    ("go 2 meteres left of the tv", OW, [C("left_of", "tv", 2.0)]),
    ("go infront of the fridge", OW, [C("in_front_of", "fridge")]),
    ("wher is 1m lft of the sofa", OW, [C("left_of", "sofa", 1.0)]),
    ("go to the fridge right now please", OW, [C("near", "fridge")]),
    ("go to the fridge, thanks", OW, [C("near", "fridge")]),
    # --- frames of reference
    ("go 1 m in front of the sofa as I see it", OW, [C("in_front_of", "sofa", 1.0, "relative")]),
    ("go to the left of the sofa from here", OW, [C("left_of", "sofa", None, "relative")]),
    ("go left of the armchair from where I stand", OW, [C("left_of", "armchair", None, "relative")]),
    ("go to the right of the bed from the bed's point of view", OW, [C("right_of", "bed", None, "intrinsic")]),
    ("go 1 m to the left of the sofa from its point of view", OW, [C("left_of", "sofa", 1.0, "intrinsic")]),
    ("where is 3 ft in front of the sofa as seen from the sofa", OW, [C("in_front_of", "sofa", 3 * FT, "intrinsic")]),
    ("from my view, go 1 m to the right of the piano", OW, [C("right_of", "piano", 1.0, "relative")]),
    ("go 2 m to the bed's right side", OW, [C("right_of", "bed", 2.0, "intrinsic")]),
    ("go 2 m to the robot's left", OW, [C("left_of", V, 2.0, "relative")]),
    ("go 2 m in front of you", OW, [C("in_front_of", V, 2.0, "relative")]),
    ("what is behind the sofa from my view", OO, [C("behind", "sofa", None, "relative")]),
    ("go to the other side of the table", OW, [C("behind", "table", None, "relative")]),
    ("stop 2 m before the door", OW, [C("in_front_of", "door", 2.0, "auto")]),
    # --- pronouns and bare directions
    ("go to the sofa and then 1 m to its left", OW, [C("left_of", "sofa", 1.0, "intrinsic")]),
    ("go to the sofa and stand 1 m to its left", OW, [C("left_of", "sofa", 1.0, "intrinsic")]),
    ("go to the fridge, then 2 m to the right", OW, [C("right_of", "fridge", 2.0)]),
    ("go 1 m to the left of the sofa and 2 m in front of it", OW,
     [C("left_of", "sofa", 1.0), C("in_front_of", "sofa", 2.0)]),
    ("go to the sofa and the tv and stand between them", OW, [C("between", "sofa", a2="tv")]),
    ("move forward 1 m", OW, [C("in_front_of", V, 1.0, "relative")]),
    ("go 2 m to the left", OW, [C("left_of", V, 2.0, "relative")]),
    ("back up 1 m", OW, [C("behind", V, 1.0, "relative")]),
    ("go straight ahead 2 meters", OW, [C("in_front_of", V, 2.0, "relative")]),
    ("turn and go 1 m backwards", OW, [C("behind", V, 1.0, "relative")]),
    # --- numbers and units
    ("go half a meter in front of the fridge", OW, [C("in_front_of", "fridge", 0.5)]),
    ("go one and a half meters behind the desk", OW, [C("behind", "desk", 1.5)]),
    ("go a meter and a half to the right of the bookshelf", OW, [C("right_of", "bookshelf", 1.5)]),
    ("go a quarter of a meter to the left of the lamp", OW, [C("left_of", "lamp", 0.25)]),
    ("go 1/2 m behind the plant", OW, [C("behind", "plant", 0.5)]),
    ("go twenty centimeters to the left of the mirror", OW, [C("left_of", "mirror", 0.2)]),
    ("go 6 inches to the right of the nightstand", OW, [C("right_of", "nightstand", 6 * IN)]),
    ("go 2 yards in front of the wardrobe", OW, [C("in_front_of", "wardrobe", 2 * YD)]),
    ("go 1.5 ft behind the stool", OW, [C("behind", "stool", 1.5 * FT)]),
    ("go 300 mm left of the sink", OW, [C("left_of", "sink", 0.3)]),
    ("go 2 metres to the left of the cabinet", OW, [C("left_of", "cabinet", 2.0)]),
    ("go 3' behind the door", OW, [C("behind", "door", 3 * FT)]),
    ("go 5 feet 6 inches from the wall", OW, [C("at_distance", "wall", 5 * FT + 6 * IN)]),
    ("go 2 ft 6 in left of the tv", OW, [C("left_of", "tv", 2 * FT + 6 * IN)]),
    ("go one point five meters right of the oven", OW, [C("right_of", "oven", 1.5)]),
    ("go a hundred and fifty centimeters behind the bed", OW, [C("behind", "bed", 1.5)]),
    ("go 1,5 m in front of the shelf", OW, [C("in_front_of", "shelf", 1.5)]),
    ("go three quarters of a metre left of the desk", OW, [C("left_of", "desk", 0.75)]),
    ("go to about a foot behind the chair", OW, [C("behind", "chair", FT, hedged=True)]),
    # --- hedges and vague quantities
    ("go a few feet to the right of the dresser", OW, [C("right_of", "dresser", 3 * FT, hedged=True)]),
    ("go roughly 3 m in front of the tv", OW, [C("in_front_of", "tv", 3.0, hedged=True)]),
    ("go around 1 m behind the sofa", OW, [C("behind", "sofa", 1.0, hedged=True)]),
    ("go approximately 2.5 meters left of the door", OW, [C("left_of", "door", 2.5, hedged=True)]),
    ("go ~1 m to the right of the oven", OW, [C("right_of", "oven", 1.0, hedged=True)]),
    ("go 2 m or so in front of the fridge", OW, [C("in_front_of", "fridge", 2.0, hedged=True)]),
    ("go 2 m to the right of the fridge or so", OW, [C("right_of", "fridge", 2.0, hedged=True)]),
    ("go 2-3 m in front of the tv", OW, [C("in_front_of", "tv", 2.5, hedged=True)]),
    ("go between 2 and 3 meters from the tv", OW, [C("at_distance", "tv", 2.5, hedged=True)]),
    # --- several clauses, between, distances, directions
    ("go 1 m to the left of the sofa and 2 m in front of the tv", OW,
     [C("left_of", "sofa", 1.0), C("in_front_of", "tv", 2.0)]),
    ("go near the sink and near the oven", OW, [C("near", "sink"), C("near", "oven")]),
    ("place it near the sink and the microwave", OW, [C("near", "sink"), C("near", "microwave")]),
    ("stand between the sofa and the coffee table", OW, [C("between", "sofa", a2="coffee table")]),
    ("go between the two chairs", OW, [C("between", "chair", a2="chair")]),
    ("go in between the bed and the wardrobe", OW, [C("between", "bed", a2="wardrobe")]),
    ("go to the middle of the sofa and the tv", OW, [C("between", "sofa", a2="tv")]),
    ("go between the chair next to the door and the table", OW,
     [C("between", R("chair", rels=(("near", "door"),)), a2="table")]),
    ("go to the center of the kitchen", OW, [C("in", "kitchen")]),
    ("go 2 m from the door", OW, [C("at_distance", "door", 2.0)]),
    ("go 3 feet away from the tv", OW, [C("at_distance", "tv", 3 * FT)]),
    ("go within 1 m of the desk", OW, [C("near", "desk", 1.0)]),
    ("go 2 m towards the window", OW, [C("towards", "window", 2.0)]),
    ("go 1 m from the sofa towards the door", OW, [C("towards", "sofa", 1.0, a2="door")]),
    ("go 2 m towards the window from the sofa", OW, [C("towards", "sofa", 2.0, a2="window")]),
    ("go away from the door", OW, [C("away_from", "door")]),
    ("go 2 m from the sofa away from the window", OW, [C("away_from", "sofa", 2.0, a2="window")]),
    ("go to the spot closest to the window", OW, [C("closest_to", "window")]),
    ("go to the point 2 m left of the sofa", OW, [C("left_of", "sofa", 2.0)]),
    ("go as far as possible from the tv", OW, [C("farthest_from", "tv")]),
    ("go 2 m south of the sofa", OW, [C("south_of", "sofa", 2.0, "absolute")]),
    ("go east of the kitchen island", OW, [C("east_of", "kitchen island", None, "absolute")]),
    ("go to the north side of the table", OW, [C("north_of", "table", None, "absolute")]),
    ("go 1 m north east of the bed", OW, [C("north_of", "bed", 1.0, "absolute"), C("east_of", "bed", 1.0, "absolute")]),
    ("go on top of the table", OW, [C("on", "table")]),
    ("put the mug on the coffee table", OW, [C("on", "coffee table")]),
    ("place the book on top of the shelf", OW, [C("on", "shelf")]),
    ("put the box under the desk", OW, [C("below", "desk")]),
    ("go above the sink", OW, [C("above", "sink")]),
    ("go 30 cm above the table", OW, [C("above", "table", 0.3)]),
    ("go underneath the table", OW, [C("below", "table")]),
    ("go beneath the desk", OW, [C("below", "desk")]),
    ("go beside the armchair", OW, [C("near", "armchair")]),
    ("go by the window", OW, [C("near", "window")]),
    ("stand close to the piano", OW, [C("near", "piano")]),
    ("stand at the door", OW, [C("near", "door")]),
    ("stand right next to the door", OW, [C("near", "door")]),
    ("go right in front of the tv", OW, [C("in_front_of", "tv")]),
    ("go closest to the fridge", OW, [C("closest_to", "fridge")]),
    # --- anchors: attributes, compounds, nested modifiers
    ("go next to the bookshelf in the living room", OW, [C("near", R("bookshelf", rels=(("in", "living room"),)))]),
    ("go to the lamp on the desk", OW, [C("near", R("lamp", rels=(("on", "desk"),)))]),
    ("go to the chair by the window in the office", OW,
     [C("near", R("chair", rels=(("near", R("window", rels=(("in", "office"),))),)))]),
    ("place the mug on top of the coffee table next to the sofa", OW,
     [C("on", R("coffee table", rels=(("near", "sofa"),)))]),
    ("go to the small red chair", OW, [C("near", R("chair", "small", "red"))]),
    ("go to the big wooden table", OW, [C("near", R("table", "big", "wooden"))]),
    ("go to the 2 seater sofa", OW, [C("near", R("sofa", "2 seater"))]),
    ("go to the two-seater couch", OW, [C("near", R("couch", "2 seater"))]),
    ("go to the L-shaped couch by the window", OW, [C("near", R("couch", "l shaped", rels=(("near", "window"),)))]),
    ("go to the dark grey armchair", OW, [C("near", R("armchair", "dark grey"))]),
    ("go to the second chair", OW, [C("near", R("chair", "second"))]),
    ("go to the chair on the left", OW, [C("near", R("chair", rels=(("left_of", V),)))]),
    ("go 1 m to the right of the nearest chair", OW, [C("right_of", R("chair", rels=(("closest_to", V),)), 1.0)]),
    ("go to the closest chair to the door", OW, [C("near", R("chair", rels=(("closest_to", "door"),)))]),
    ("go to the chest of drawers", OW, [C("near", "chest of drawers")]),
    ("go to the trash cans", OW, [C("near", "trash can")]),
    ("wait by the front door", OW, [C("near", "front door")]),
    ("go to the kitchen", OW, [C("in", "kitchen")]),
    # --- object-to-object questions, and where-questions
    ("what is to the right of the fridge?", OO, [C("right_of", "fridge")]),
    ("what's next to the bed", OO, [C("near", "bed")]),
    ("which object is closest to the door", OO, [C("closest_to", "door")]),
    ("what is the closest object to the fridge", OO, [C("closest_to", "fridge")]),
    ("what is the object 2 m in front of the bed", OO, [C("in_front_of", "bed", 2.0)]),
    ("which chair is next to the window", OO, [C("near", "window")]),
    ("is there anything on the table?", OO, [C("on", "table")]),
    ("is there a chair near the door?", OO, [C("near", "door")]),
    ("what lies between the sofa and the tv", OO, [C("between", "sofa", a2="tv")]),
    ("which thing is approximately 1 m to the left of the sink", OO, [C("left_of", "sink", 1.0, hedged=True)]),
    ("tell me what is in front of the tv", OO, [C("in_front_of", "tv")]),
    ("what do you see to the left of the oven", OO, [C("left_of", "oven")]),
    ("name the object above the sink", OO, [C("above", "sink")]),
    ("where is the fridge", OW, [C("near", "fridge")]),
    ("where's the bicycle", OW, [C("near", "bicycle")]),
    ("where is 2 m to the left of the washing machine?", OW, [C("left_of", "washing machine", 2.0)]),
    # --- verbs
    ("go in front of the tv", OW, [C("in_front_of", "tv")]),
    ("get in front of the sofa", OW, [C("in_front_of", "sofa")]),
    ("head to the bedroom", OW, [C("in", "bedroom")]),
    ("return to the sofa", OW, [C("near", "sofa")]),
    ("approach the armchair", OW, [C("near", "armchair")]),
    ("go over to the window", OW, [C("near", "window")]),
    ("go back to the fridge", OW, [C("near", "fridge")]),
    ("park 1 m from the charging station", OW, [C("at_distance", "charging station", 1.0)]),
    ("park the robot next to the charger", OW, [C("near", "charger")]),
    ("Please go stand near the blue armchair", OW, [C("near", R("armchair", "blue"))]),
    ("enter the kitchen", OW, [C("in", "kitchen")]),
    ("show me where the fridge is", OW, [C("near", "fridge")]),
    ("I want to know what is behind the tv", OO, [C("behind", "tv")]),
    ("What object is closest to me?", OO, [C("closest_to", V)]),
    # --- spoken-language debris and more anchor forms
    ("um go to the uh fridge", OW, [C("near", "fridge")]),
    ("okay robot now go 1 m to the right of the sofa", OW, [C("right_of", "sofa", 1.0)]),
    ("Take me to the area between the bed and the dresser.", OW, [C("between", "bed", a2="dresser")]),
    ("Go to the bedroom, next to the bed", OW, [C("in", "bedroom"), C("near", "bed")]),
    ("go 2m south-west of the table", OW,
     [C("south_of", "table", 2.0, "absolute"), C("west_of", "table", 2.0, "absolute")]),
    ("go to the kitchen's sink", OW, [C("near", R("sink", rels=(("in", "kitchen"),)))]),
    ("go 1 m in front of the living room's tv", OW, [C("in_front_of", R("tv", rels=(("in", "living room"),)), 1.0)]),
    ("go to the table in the middle of the room", OW, [C("near", R("table", rels=(("in", "room"),)))]),
    ("go to the second chair from the left", OW, [C("near", R("chair", "second", rels=(("left_of", V),)))]),
    ("go to the far chair", OW, [C("near", R("chair", rels=(("farthest_from", V),)))]),
    ("which is the closest chair to the door", OO, [C("closest_to", "door")]),
    ("go 1 m to the left of the chair that is next to the table", OW,
     [C("left_of", R("chair", rels=(("near", "table"),)), 1.0)]),
]


def _ref(r: Referent) -> tuple:
    return (r.head, tuple(r.attributes), tuple((rel.predicate, _ref(rel.anchor)) for rel in r.relations))


@pytest.fixture(scope="module")
def orch() -> Orchestrator:
    return Orchestrator()


@pytest.mark.parametrize("text,qtype,expected", CASES, ids=[c[0][:60] for c in CASES])
def test_phrasing(orch: Orchestrator, text: str, qtype: str, expected: list[tuple]) -> None:
    q = orch.parse(text)
    assert q.type == qtype
    assert q.backend == "embedded"
    assert q.query == text.strip()
    assert_clauses(q, expected)


def assert_clauses(q, expected: list[tuple]) -> None:
    """The parsed clauses equal `expected` (predicate, anchor, anchor2, distance, frame, hedged)."""
    got = [(c.predicate, _ref(c.anchor), None if c.anchor2 is None else _ref(c.anchor2), c.distance_m, c.frame,
            c.hedged) for c in q.clauses]
    assert len(got) == len(expected), got
    for g, e in zip(got, expected):
        assert g[:3] == e[:3], g
        assert (g[3] is None) == (e[3] is None), g
        if e[3] is not None:
            assert abs(g[3] - e[3]) < 1e-9, g
        assert g[4:] == e[4:], g


def test_corpus_is_the_test_set() -> None:
    assert len(CASES) >= 80
    assert [c[0] for c in CASES] == list(PHRASINGS)


def test_exact_unit_conversions(orch: Orchestrator) -> None:
    assert orch.parse("go 3 feet left of the tv").clauses[0].distance_m == 0.9144
    assert orch.parse("go 1 inch left of the tv").clauses[0].distance_m == 0.0254
    assert orch.parse("go one and a half feet left of the tv").clauses[0].distance_m == 0.4572
    assert orch.parse("go 1 yard left of the tv").clauses[0].distance_m == 0.9144


def test_referent_text_and_json(orch: Orchestrator) -> None:
    q = orch.parse("where is 1 meter to the right of the trash can close to the bicycle?")
    a = q.clauses[0].anchor
    assert a.text == "the trash can close to the bicycle"
    assert a.relations[0].anchor.text == "the bicycle"
    d = q.to_json()
    assert set(d) == {"query", "type", "clauses", "ignored"} and d["ignored"] == []
    assert set(d["clauses"][0]) == {"predicate", "anchor", "anchor2", "distance_m", "frame", "hedged"}
    assert set(d["clauses"][0]["anchor"]) == {"text", "head", "part", "ordinal", "attributes", "relations"}


def test_parse_detailed_reports_theme_and_target(orch: Orchestrator) -> None:
    r = orch.parse_detailed("place the cup near the sink and to the left of the microwave")
    assert r.theme is not None and r.theme.head == "cup" and r.verb == "place" and r.fallback_reason is None
    r = orch.parse_detailed("which chair is next to the window")
    assert r.target is not None and r.target.head == "chair"


def test_real_words_stay_nouns(orch: Orchestrator) -> None:
    from mapg_robot.grounding.orchestrator.normalize import english_words

    if not english_words():
        pytest.skip("Debian's WordNet index files are not installed")
    for noun in ("tree", "lock", "flower", "post", "ring", "band"):
        assert orch.parse(f"go 1 m left of the {noun}").clauses[0].anchor.head == noun


def test_deterministic(orch: Orchestrator) -> None:
    a = [orch.parse(t).to_json() for t in PHRASINGS[:30]]
    b = [orch.parse(t).to_json() for t in PHRASINGS[:30]]
    assert a == b
