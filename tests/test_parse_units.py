"""Building blocks of the embedded Orchestrator: numbers and units, normalisation and spelling
correction, noun phrases, and the strict clause-JSON validator."""

from __future__ import annotations

import math

import pytest

from mapg_robot.grounding.orchestrator.normalize import correct_word, tokenize
from mapg_robot.grounding.orchestrator.noun_phrase import parse_np, singular
from mapg_robot.grounding.orchestrator.numbers import Metric, UnitlessNumber, parse_metric
from mapg_robot.grounding.orchestrator.schema import SchemaError, validate_query
from mapg_robot.grounding.orchestrator.tokens import Tokens


@pytest.mark.parametrize("text,metres,hedged", [
    ("two meters", 2.0, False), ("2m", 2.0, False), (".5 m", 0.5, False), ("1,5 m", 1.5, False),
    ("one and a half metres", 1.5, False), ("a meter and a half", 1.5, False), ("half a meter", 0.5, False),
    ("a half meter", 0.5, False), ("quarter of a meter", 0.25, False), ("three quarters of a meter", 0.75, False),
    ("1/2 m", 0.5, False), ("1 1/2 m", 1.5, False), ("½ m", 0.5, False), ("twenty five cm", 0.25, False),
    ("a hundred and fifty centimetres", 1.5, False), ("one point five m", 1.5, False), ("50cm", 0.5, False),
    ("300 mm", 0.3, False), ("3 ft", 0.9144, False), ("3 feet", 0.9144, False), ("a foot", 0.3048, False),
    ("6 in", 0.1524, False), ("2 inches", 0.0508, False), ("5 feet 6 inches", 1.6764, False),
    ("1 m 20 cm", 1.2, False), ("2 yd", 1.8288, False), ("a yard", 0.9144, False), ("3'", 0.9144, False),
    ("about 2 m", 2.0, True), ("roughly 2 m", 2.0, True), ("~2 m", 2.0, True), ("approx. 2 m", 2.0, True),
    ("2 m or so", 2.0, True), ("2m-ish", 2.0, True), ("a couple of meters", 2.0, True), ("a few feet", 0.9144, True),
    ("2-3 m", 2.5, True), ("exactly 2 m", 2.0, False),
])
def test_metric(text: str, metres: float, hedged: bool) -> None:
    m = parse_metric(Tokens(tokenize(text)), 0)
    assert isinstance(m, Metric) and m.value_m is not None
    assert abs(m.value_m - metres) < 1e-9 and m.hedged == hedged


def test_unitless_and_non_metrics() -> None:
    assert isinstance(parse_metric(Tokens(tokenize("2 right of")), 0), UnitlessNumber)
    assert isinstance(parse_metric(Tokens(tokenize("2 in front of")), 0), UnitlessNumber)
    assert parse_metric(Tokens(tokenize("two seater sofa")), 0) is None
    assert parse_metric(Tokens(tokenize("the fridge")), 0) is None
    m = parse_metric(Tokens(tokenize("roughly in front")), 0)
    assert isinstance(m, Metric) and m.value_m is None and m.hedged


def test_tokenize() -> None:
    assert tokenize("Go 2M right of teh fridge!") == ["go", "2", "m", "right", "of", "the", "fridge"]
    assert tokenize("what's the sofa's left") == ["what", "is", "the", "sofa", "'s", "left"]
    assert tokenize("it's left") == ["its", "left"]
    assert tokenize("the L-shaped sofa") == ["the", "l", "shaped", "sofa"]
    assert tokenize("the 2nd chair") == ["the", "second", "chair"]


@pytest.mark.parametrize("typo,fixed", [("teh", "the"), ("rigth", "right"), ("lfet", "left"), ("behnd", "behind"),
                                         ("fornt", "front"), ("meetrs", "meters"), ("towrads", "towards")])
def test_spelling_correction(typo: str, fixed: str) -> None:
    assert correct_word(typo) == fixed


@pytest.mark.parametrize("word", ["light", "lift", "hat", "bin", "tv", "fridge", "sofa", "name", "rug", "mat"])
def test_real_words_are_not_corrected(word: str) -> None:
    assert correct_word(word) == word


@pytest.mark.parametrize("plural,single", [("chairs", "chair"), ("shelves", "shelf"), ("benches", "bench"),
                                           ("boxes", "box"), ("glass", "glass"), ("libraries", "library"),
                                           ("sofas", "sofa"), ("tvs", "tv"), ("bus", "bus")])
def test_singular(plural: str, single: str) -> None:
    assert singular(plural) == single


def test_noun_phrase_nesting() -> None:
    t = Tokens(tokenize("the small white lamp on the desk next to the bed in the bedroom"))
    np = parse_np(t, 0)
    assert np is not None and np.end == len(t)
    r = np.ref
    assert (r.head, r.attributes) == ("lamp", ["small", "white"])
    desk = r.relations[0].anchor
    assert r.relations[0].predicate == "on" and desk.head == "desk"
    bed = desk.relations[0].anchor
    assert desk.relations[0].predicate == "near" and bed.head == "bed"
    assert bed.relations[0].predicate == "in" and bed.relations[0].anchor.head == "bedroom"


GOOD = {"type": "object_to_world", "clauses": [{"predicate": "between", "anchor": {"head": "sofa"},
                                                "anchor2": {"head": "tv", "text": "the TV"}, "distance_m": None,
                                                "frame": "auto"}]}


def test_validator_accepts_and_normalises() -> None:
    q = validate_query(GOOD, "between the sofa and the tv")
    assert q.backend == "llm" and q.clauses[0].anchor2 is not None and q.clauses[0].anchor.text == "sofa"


@pytest.mark.parametrize("change", [
    {"predicate": "next_to"}, {"distance_m": -0.1}, {"distance_m": math.inf}, {"distance_m": True},
    {"anchor": {"head": ""}}, {"anchor2": None}, {"frame": "map"}, {"hedged": "yes"},
    {"anchor": {"head": "sofa", "relations": [{"predicate": "beside", "anchor": {"head": "tv"}}]}},
])
def test_validator_rejects(change: dict) -> None:
    import copy

    bad = copy.deepcopy(GOOD)
    bad["clauses"][0].update(change)
    with pytest.raises(SchemaError):
        validate_query(bad, "x")
