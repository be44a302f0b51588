"""The phrasing corpus failure breakdown: which clause field differs, counted, with no sentence in it."""

from mapg_robot.bench.phrasing import Item, diff, score
from mapg_robot.bench.phrasing_breakdown import details, fields, reason_template
from mapg_robot.grounding.orchestrator import Orchestrator


def _ref(head, part=None, relations=()):
    return {"head": head, "part": part, "ordinal": None, "attributes": [], "relations": list(relations)}


def _clause(pred, anchor, dist=None):
    return {"predicate": pred, "anchor": anchor, "anchor2": None, "distance_m": dist, "frame": "auto"}


def _q(*clauses):
    return {"type": "object_to_world", "clauses": list(clauses)}


def test_each_wrong_field_is_filed_under_its_class():
    e = _q(_clause("at_distance", _ref("bunk bed", relations=[{"predicate": "near", "anchor": _ref("door")}]), 1.0))
    g = _q(_clause("near", _ref("bed"), 100.0))
    d = diff(e, g)
    assert fields(e, g, d) == ["anchor_head", "anchor_relations", "distance_unit", "predicate"]
    assert sorted(details(e, g, d)) == ["head:words_dropped", "pred:at_distance>near", "rel:missing"]
    assert fields(e, None, diff(e, None)) == ["refused"]
    assert fields({"error": True}, g, diff({"error": True}, g)) == ["not_refused"]


def test_a_clause_count_says_whether_the_other_clauses_match():
    one = _clause("near", _ref("sink"))
    two = _clause("left_of", _ref("microwave"))
    assert fields(_q(one), _q(one, two), diff(_q(one), _q(one, two))) == ["clauses_more_rest_ok"]
    assert fields(_q(one, two), _q(two), diff(_q(one, two), _q(two))) == ["clauses_fewer_rest_ok"]
    other = _clause("near", _ref("oven"))
    assert fields(_q(one), _q(other, two), diff(_q(one), _q(other, two))) == ["clauses_more"]


def test_a_refusal_reason_keeps_no_user_words():
    msg = "could not find a place or an object in 'the zebra 3 feet'; did you mean 'go to the zebra'?"
    assert reason_template(msg) == "could not find a place or an object in '…'"
    assert reason_template("the command names more than one destination (sofa, tv)") == \
        "the command names more than one destination (…)"


def test_score_counts_failures_per_split_and_voice():
    orch = Orchestrator()
    items = [Item("x-1", "operator", (), "go to the fridge", _q(_clause("near", _ref("fridge")))),
             Item("x-2", "operator", (), "go to the fridge", _q(_clause("near", _ref("oven")))),
             Item("x-3", "visitor", (), "blorp", _q(_clause("near", _ref("oven"))))]
    bd = score(items, lambda t: orch.parse(t).to_json())["breakdown"]
    rows = {v: t for s in bd.values() for v, t in s["voices"].items() if v != "all"}
    assert rows["operator"]["n"] == 2 and rows["operator"]["failed"] == 1
    assert rows["operator"]["fields"] == {"anchor_head": [1, 1]}
    assert rows["visitor"]["fields"] == {"refused": [1, 1]}
    assert all("blorp" not in k for s in bd.values() for k in s["reasons"])
