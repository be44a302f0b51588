"""The embedded Orchestrator degrades instead of failing (issue 12 item 1): known answers for each class of
phrasing — polite and verbless requests, object parts, viewpoint clauses, route clauses, "the opposite side",
ordinals, disfluent transcripts, self-corrections, non-native word order, subordinate clauses and context
sentences — and the words it could not place in `ParsedQuery.ignored`. Sentences are written for these tests
(not taken from the phrasing corpus)."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

OW, OO = "object_to_world", "object_to_object"
FT = 0.3048


def A(head: str, part: str | None = None, ordinal: int | None = None, rels: tuple = ()) -> tuple:
    return (head, part, ordinal, tuple((p, r if isinstance(r, tuple) else A(r)) for p, r in rels))


def C(pred: str, anchor, d: float | None = None, frame: str = "auto", a2=None) -> tuple:
    return (pred, anchor if isinstance(anchor, tuple) else A(anchor),
            None if a2 is None else (a2 if isinstance(a2, tuple) else A(a2)), d, frame)


def _ref(r: Referent) -> tuple:
    return (r.head, r.part, r.ordinal, tuple((x.predicate, _ref(x.anchor)) for x in r.relations))


CASES: list[tuple[str, str, list[tuple]]] = [
    # polite and verbless requests
    ("I'd like you 2 m to the left of the piano", OW, [C("left_of", "piano", 2.0)]),
    ("I need you over by the printer", OW, [C("near", "printer")]),
    ("Can I ask you to wait next to the lamp?", OW, [C("near", "lamp")]),
    ("Please, if you could stop by the window.", OW, [C("near", "window")]),
    ("Excuse me, what's under the desk?", OO, [C("below", "desk")]),
    ("If you don't mind me asking, where is the kettle?", OW, [C("near", "kettle")]),
    ("The armchair by the door, please.", OW, [C("near", A("armchair", rels=(("near", "door"),)))]),
    # object parts
    ("wait at the head of the bed", OW, [C("near", A("bed", "head"))]),
    ("stand 50 cm from the corner of the table", OW, [C("at_distance", A("table", "corner"), 0.5)]),
    ("go to the far end of the bench", OW, [C("near", A("bench", "end"))]),
    ("hover 20 cm above the top of the stove", OW, [C("above", A("stove", "top"), 0.2)]),
    ("stay a meter from back of the couch", OW, [C("at_distance", A("couch", "back"), 1.0)]),
    ("park by the side of the dishwasher", OW, [C("near", A("dishwasher", "side"))]),
    ("go to the front side of the oven", OW, [C("near", A("oven", "front"))]),
    ("go to the sofa and stop 1 m from the end", OW, [C("at_distance", A("sofa", "end"), 1.0)]),
    # "X of Y" that is no part
    ("go to the painting of the boat", OW, [C("near", "painting")]),
    ("what is on the top shelf of the cupboard", OO, [C("on", A("shelf", rels=(("in", "cupboard"),)))]),
    ("go to the row of chairs", OW, [C("near", "chair")]),
    # viewpoint clauses
    ("go to the right of the sofa for someone sitting on it", OW, [C("right_of", "sofa", None, "intrinsic")]),
    ("go to the left for a person lying in the bed", OW, [C("left_of", "bed", None, "intrinsic")]),
    ("stand 1 m in front of the fridge as it faces", OW, [C("in_front_of", "fridge", 1.0, "intrinsic")]),
    ("go left of the lamp, how I see it from here", OW, [C("left_of", "lamp", None, "relative")]),
    ("go to the left of the couch as seen by someone sitting on it", OW, [C("left_of", "couch", None, "intrinsic")]),
    ("stand to the left of the sofa as the sofa sees it", OW, [C("left_of", "sofa", None, "intrinsic")]),
    ("go to the left of the tv when you look at it", OW, [C("left_of", "tv", None, "relative")]),
    ("go to the right of the bed for someone in the bed", OW, [C("right_of", "bed", None, "intrinsic")]),
    ("go to the left of the sofa if you were sitting on it", OW, [C("left_of", "sofa", None, "intrinsic")]),
    ("stand to the right of the desk when you are sitting at it", OW, [C("right_of", "desk", None, "intrinsic")]),
    # route clauses
    ("go 2 m past the sofa in the direction of the door", OW, [C("towards", "sofa", 2.0, a2="door")]),
    ("From the fridge, drive 3 m towards the window", OW, [C("towards", "fridge", 3.0, a2="window")]),
    ("go through the hallway, past the stairs, and wait 1 m from the desk", OW, [C("at_distance", "desk", 1.0)]),
    ("wait 1 m from the sink and away from the oven", OW, [C("at_distance", "sink", 1.0), C("away_from", "oven")]),
    # the opposite side
    ("wait on the opposite side of the desk", OW, [C("near", A("desk", "side"))]),
    ("go to the lamp on the opposite side of the kitchen", OW, [C("near", A("lamp", rels=(("in", "kitchen"),)))]),
    ("stand opposite the tv", OW, [C("in_front_of", "tv")]),
    ("go to the far side of the table", OW, [C("near", A("table", "side"))]),
    ("wait on the far side of the kitchen", OW, [C("in", A("kitchen", "side"))]),
    # ordinals
    ("go to the third table from the window", OW, [C("near", A("table", None, 3, (("closest_to", "window"),)))]),
    ("go to the last door", OW, [C("near", A("door", None, -1))]),
    ("what is on the 2nd shelf?", OO, [C("on", A("shelf", None, 2))]),
    ("go to the 12th chair", OW, [C("near", A("chair", None, 12))]),
    ("go to the chair second from the door", OW, [C("near", A("chair", None, 2, (("closest_to", "door"),)))]),
    ("go to the second to last bed", OW, [C("near", A("bed", None, -2))]),
    # disfluent speech
    ("go to the, uh, sink", OW, [C("near", "sink")]),
    ("go go to the the sofa", OW, [C("near", "sofa")]),
    ("um so like wait by the door", OW, [C("near", "door")]),
    ("go to meters left of the couch", OW, [C("left_of", "couch", 2.0)]),
    ("go two the kitchen", OW, [C("in", "kitchen")]),
    ("put two cups on the table", OW, [C("on", "table")]),
    # self-corrections keep the corrected words
    ("go to the sofa no wait the armchair", OW, [C("near", "armchair")]),
    ("go right no left of the bed", OW, [C("left_of", "bed")]),
    ("stand behind uh sorry in front of the desk", OW, [C("in_front_of", "desk")]),
    ("go to the kitchen, actually the bathroom", OW, [C("in", "bathroom")]),
    # non-native word order, article drops, prepositions
    ("go near fridge left side 1 meter", OW, [C("left_of", "fridge", 1.0)]),   # the side names the place
    ("sofa front 2 meter", OW, [C("in_front_of", "sofa", 2.0)]),
    ("chair and table between, go there", OW, [C("between", "chair", a2="table")]),
    ("from door away go", OW, [C("away_from", "door")]),
    ("go at left of sofa", OW, [C("left_of", "sofa")]),
    ("stay on 2 meters of the door", OW, [C("at_distance", "door", 2.0)]),
    ("go 5 m east side from main door", OW, [C("east_of", "door", 5.0, "absolute")]),
    ("go to bed 4", OW, [C("near", "bed")]),
    ("the lamp by the window - go 1m left of it", OW, [C("left_of", A("lamp", rels=(("near", "window"),)), 1.0)]),
    # misspelt nouns
    ("go near the wardrobbe", OW, [C("near", "wardrobe")]),
    # subordinate clauses and context sentences are not goals
    ("wait by the oven because I am cooking", OW, [C("near", "oven")]),
    ("stand next to the door while I tie my shoes, so you are not in the way", OW, [C("near", "door")]),
    ("When you get to the hall, go to the coat rack", OW, [C("near", "coat rack")]),
    ("I am new here. Could you take me to the kitchen?", OW, [C("in", "kitchen")]),
    ("The kids are asleep upstairs, so please quietly go to the kitchen.", OW, [C("in", "kitchen")]),
    ("My back hurts today. Could you bring me to the armchair?", OW, [C("near", "armchair")]),
    ("The floor is wet near the sink, so stop by the fridge instead.", OW, [C("near", "fridge")]),
    ("To help me, go to the shelf.", OW, [C("near", "shelf")]),
    ("Before the meeting starts, go and wait by the projector.", OW, [C("near", "projector")]),
    # apposition and trailing modifiers
    ("go to the chair by the desk, the red one next to the lamp", OW,
     [C("near", A("chair", rels=(("near", "desk"), ("near", "lamp"))))]),
    ("go to the fridge, in the kitchen", OW, [C("near", A("fridge", rels=(("in", "kitchen"),)))]),
    ("stop 1 m 20 from the door", OW, [C("at_distance", "door", 1.2)]),
    ("go near the door, within 1 m of it", OW, [C("near", "door", 1.0)]),
    ("stand in front of the oven but not so close that I can't open it", OW, [C("in_front_of", "oven")]),
    ("I can't find the kitchen", OW, [C("in", "kitchen")]),
    # more non-native forms
    ("go to left of fridge with 1 meter", OW, [C("left_of", "fridge", 1.0)]),
    ("go left 1 meter from fridge", OW, [C("left_of", "fridge", 1.0)]),
    ("please wait close from the sink", OW, [C("near", "sink")]),
    ("where stays the kettle?", OW, [C("near", "kettle")]),
    ("go where the sofa is", OW, [C("near", "sofa")]),
    ("go to the place where is the lamp", OW, [C("near", "lamp")]),
    ("i want that you go to the window", OW, [C("near", "window")]),
    ("go between of bed and wardrobe", OW, [C("between", "bed", a2="wardrobe")]),
    ("go 3 meter in direction to the door", OW, [C("towards", "door", 3.0)]),
    # the goal said in a "when/until" clause
    ("stop when you are next to the fridge", OW, [C("near", "fridge")]),
    ("go until you reach the window", OW, [C("near", "window")]),
    # routes and viewer-centred trailers
    ("go out of the lift, turn left down the hall, and park 2 m from the door", OW, [C("at_distance", "door", 2.0)]),
    ("wait next to the sink, with the window behind you", OW, [C("near", "sink"), C("in_front_of", "window")]),
    ("stand at the end of the table, on the opposite side from the tv", OW,
     [C("near", A("table", "end", rels=(("farthest_from", "tv"),)))]),
    ("stay out of the doorway", OW, [C("away_from", "doorway")]),
    ("lamp, foot of it, wait there", OW, [C("near", A("lamp", "foot"))]),
    ("go to the back of the kitchen", OW, [C("in", A("kitchen", "back"))]),
    ("take me to the counter at the back of the shop", OW, [C("near", A("counter", rels=(("in", A("shop", "back")),)))]),
    ("wait behind the last row of chairs", OW, [C("behind", A("chair", None, -1))]),
    ("where is the first aid kit", OW, [C("near", "first aid kit")]),
    # spoken hesitations, polite searches, operator shorthand
    ("go next to the uh what's it called the microwave", OW, [C("near", "microwave")]),
    ("go over there by the plant", OW, [C("near", "plant")]),
    ("I'm looking for the cafeteria", OW, [C("in", "cafeteria")]),
    ("could you direct me to the lift", OW, [C("near", "lift")]),
    ("goto fridge", OW, [C("near", "fridge")]),
    ("My bag is on the chair, could you wait next to the door?", OW, [C("near", "door")]),
    ("go and check the window in the study", OW, [C("near", A("window", rels=(("in", "study"),)))]),
    # lengths without a number, ranges, "against"
    ("wait a few steps from the door", OW, [C("near", "door")]),
    ("stand an arm's length from the shelf", OW, [C("near", "shelf")]),
    ("go two paces to the left of the sofa", OW, [C("left_of", "sofa")]),
    ("stand about a metre or two from the door", OW, [C("at_distance", "door", 1.5)]),
    ("stand right up against the wall", OW, [C("near", "wall")]),
    ("wait at the top of the stairs", OW, [C("near", A("stairs", "top"))]),
    ("bring this to the living room table", OW, [C("near", "living room table")]),
    ("go to the kitchen and then to the fridge", OW, [C("in", "kitchen"), C("near", "fridge")]),
    # questions
    ("What's that thing to the left of the oven?", OO, [C("left_of", "oven")]),
    ("Anything under the bed?", OO, [C("below", "bed")]),
    ("Which of the lamps is nearest to the sofa?", OO, [C("closest_to", "sofa")]),
    ("What is on the third shelf from the bottom?", OO, [C("on", A("shelf", None, 3))]),
    # possessive and compound parts
    ("go to the bed's foot", OW, [C("near", A("bed", "foot"))]),
    ("stand beside the arm of the sofa", OW, [C("near", A("sofa", "arm"))]),
    ("go to the backside of the sofa", OW, [C("near", A("sofa", "back"))]),
    ("stand 1 m from the table's edge", OW, [C("at_distance", A("table", "edge"), 1.0)]),
    ("wait near the head end of the bed", OW, [C("near", A("bed", "head"))]),
    ("go to the middle of the rug", OW, [C("near", A("rug", "middle"))]),
    ("move to the conveyor end", OW, [C("near", A("conveyor", "end"))]),
    ("stand to the right of the oven, level with its handle", OW,
     [C("right_of", "oven"), C("near", A("oven", "handle"))]),
    ("wait 2 m from the door, on the same side as the lockers", OW, [C("at_distance", "door", 2.0), C("near", "locker")]),
    ("go to the third picture along the hallway from the stairs", OW,
     [C("near", A("picture", None, 3, (("closest_to", "stairs"), ("in", "hallway"))))]),
    ("go between the desk and the coffee table, under the edge of the table", OW,
     [C("between", "desk", a2="coffee table"), C("below", A("coffee table", "edge"))]),
    ("go to the kitchen, to the fridge", OW, [C("in", "kitchen"), C("near", "fridge")]),
    ("first go to the kitchen, after near the sink", OW, [C("in", "kitchen"), C("near", "sink")]),
    ("go to the sofa which is in front tv", OW, [C("near", A("sofa", rels=(("in_front_of", "tv"),)))]),
    ("wait 1 m from the heater underneath the window", OW,
     [C("at_distance", A("heater", rels=(("below", "window"),)), 1.0)]),
    ("go to the lamp, then stand 1 m from the plant next to it", OW,
     [C("near", "lamp"), C("at_distance", A("plant", rels=(("near", "lamp"),)), 1.0)]),
    ("go to the printer in the store room down the hall from the lab", OW,
     [C("near", A("printer", rels=(("in", A("store room", rels=(("near", "lab"),))),)))]),
    ("go to the centre of the hall", OW, [C("in", A("hall", "centre"))]),
    ("stop 1 m from the fire door on the kitchen side", OW, [C("at_distance", "fire door", 1.0), C("in", "kitchen")]),
    ("table on top", OW, [C("on", "table")]),
    ("the window near, wait", OW, [C("near", "window")]),
    ("go you to the kitchen", OW, [C("in", "kitchen")]),
    ("door front 2 meter stop", OW, [C("in_front_of", "door", 2.0)]),
    ("go in the kitchen to the fridge", OW, [C("in", "kitchen"), C("near", "fridge")]),
    ("go to the chair, which stands by the window", OW, [C("near", A("chair", rels=(("near", "window"),)))]),
    ("put you behind the sofa", OW, [C("behind", "sofa")]),
    ("go to sofa only", OW, [C("near", "sofa")]),
    ("go to the place of the bed", OW, [C("near", "bed")]),
    ("go to the window in the kids' bedroom", OW, [C("near", A("window", rels=(("in", "kids bedroom"),)))]),
    # operator shorthand
    ("2m N of charger", OW, [C("north_of", "charger", 2.0, "absolute")]),
    ("move 1.5m fwd of pallet 4", OW, [C("in_front_of", "pallet", 1.5)]),
    # last resort: the one object named
    ("could you, er, the fridge, yes?", OW, [C("near", "fridge")]),
    ("the kitchen would be nice", OW, [C("in", "kitchen")]),
    ("wait for a second by the door", OW, [C("near", "door")]),
]


@pytest.fixture(scope="module")
def orch() -> Orchestrator:
    return Orchestrator()


@pytest.mark.parametrize("text,qtype,expected", CASES, ids=[c[0][:60] for c in CASES])
def test_degrade_phrasing(orch: Orchestrator, text: str, qtype: str, expected: list[tuple]) -> None:
    q = orch.parse(text)
    got = [(c.predicate, _ref(c.anchor), None if c.anchor2 is None else _ref(c.anchor2), c.distance_m, c.frame)
           for c in q.clauses]
    assert q.type == qtype
    assert len(got) == len(expected), got
    for g, e in zip(got, expected):
        assert g[:3] == e[:3] and g[4] == e[4], g
        assert (g[3] is None) == (e[3] is None) and (e[3] is None or abs(g[3] - e[3]) < 1e-9), g


def test_ignored_words_are_listed(orch: Orchestrator) -> None:
    q = orch.parse("wait by the oven because I am cooking")
    assert q.ignored == ["because i am cooking"]
    assert q.to_json()["ignored"] == ["because i am cooking"]
    q = orch.parse("go to the fridge, zorble frumpy")
    assert [c.anchor.head for c in q.clauses] == ["fridge"] and q.ignored == ["zorble frumpy"]
    q = orch.parse("I am new here. Could you take me to the kitchen?")
    assert q.ignored == ["i am new here"]


def test_trailing_verbs_are_not_listed(orch: Orchestrator) -> None:
    assert orch.parse("Behind the sofa go.").ignored == []
    assert orch.parse("Two meters in front of the door, there wait.").ignored == []


def test_part_and_ordinal_in_json(orch: Orchestrator) -> None:
    a = orch.parse("go to the foot of the second bed").to_json()["clauses"][0]["anchor"]
    assert (a["head"], a["part"], a["ordinal"]) == ("bed", "foot", 2)
    a = orch.parse("go to the last chair").to_json()["clauses"][0]["anchor"]
    assert a["ordinal"] == -1 and a["part"] is None


@pytest.mark.parametrize("text,words", [
    ("not near the stove", "negated"),
    ("go to the fridge or the sofa", "alternatives"),
    ("go to the fridge and the sofa", "more than one destination"),
    ("blorp zzzt qwx", "could not find a place or an object"),
    ("thanks a lot, see you later", "could not find a place or an object"),
    ("hang on a second, let me think", "could not find a place or an object"),
    ("you are a very good robot", "could not find a place or an object"),
])
def test_still_refused(orch: Orchestrator, text: str, words: str) -> None:
    with pytest.raises(ParseError) as ei:
        orch.parse(text)
    assert words in ei.value.reason
