"""Known answers of the grounding benchmark's metrics (design.md section 5) and parse scoring."""

from __future__ import annotations

import math

import pytest

from mapg_robot.bench.grounding import metrics as M
from mapg_robot.bench.grounding.queries import ExpectedClause, quotas


def test_distance_errors() -> None:
    t = (0.0, 0.0, 0.5)
    assert M.ow_error((1.0, 2.0, 0.5), (1.0, 2.0, 0.5)) == 0.0
    assert M.ow_error((3.0, 4.0, 0.5), (0.0, 0.0, 0.5)) == pytest.approx(5.0)
    # |‖p − t‖ − ‖g − t‖|: 2 m predicted vs 1.5 m true, in any direction
    assert M.oo_error((2.0, 0.0, 0.5), (0.0, 1.5, 0.5), t) == pytest.approx(0.5)
    assert M.oo_error((0.0, -3.0, 0.5), (3.0, 0.0, 0.5), t) == pytest.approx(0.0)


def test_yaw_and_pitch() -> None:
    t = (1.0, 1.0, 0.0)
    assert M.yaw_error_deg((2.0, 1.0, 0.0), (1.0, 3.0, 0.0), t) == pytest.approx(90.0)
    assert M.yaw_error_deg((0.0, 1.0, 0.0), (2.0, 1.0, 0.0), t) == pytest.approx(180.0)
    assert M.yaw_error_deg((2.0, 2.0, 0.0), (2.0, 0.0, 0.0), t) == pytest.approx(90.0)  # wraps, never > 180
    assert M.yaw_error_deg((2.0, 1.1, 5.0), (3.0, 1.2, 0.0), t) == pytest.approx(0.0, abs=1e-9)  # height ignored
    assert M.yaw_error_deg((2.0, 1.0, 0.0), (1.0, 1.0, 1.0), t) is None  # straight above: no yaw
    assert M.yaw_error_deg((1.0, 1.0, 0.0), (2.0, 1.0, 0.0), t) == 180.0  # p at the anchor: no direction
    assert M.pitch_error_deg((2.0, 1.0, 1.0), (2.0, 1.0, 0.0), t) == pytest.approx(45.0)
    assert M.pitch_error_deg((1.0, 1.0, 2.0), (1.0, 1.0, 1.0), t) == pytest.approx(0.0)  # both straight up
    assert M.pitch_error_deg((1.0, 1.0, 0.0), (1.0, 1.0, 0.0), t) is None
    assert M.elevation_deg((1.0, 0.0, math.sqrt(3.0))) == pytest.approx(60.0)


def test_selection() -> None:
    assert M.selection(["a", "b"], "a") == (True, True)
    assert M.selection(["b", "a", "c"], "a") == (False, True)
    assert M.selection(["b", "c", "a"], "a") == (False, False)
    assert M.selection([], "a") == (False, False)


def _ref(head: str, attrs: list[str] | None = None, rels: list | None = None) -> dict:
    return {"text": head, "head": head, "attributes": attrs or [], "relations": rels or []}


def test_head_matches_compounds() -> None:
    assert M.head_matches("trash can", _ref("trash can"))
    assert M.head_matches("l shaped sofa", _ref("sofa", ["l shaped"]))
    assert M.head_matches("L shaped sofa", _ref("sofa", ["l-shaped"]))
    assert M.head_matches("2 seater sofa", _ref("sofa", ["2 seater"]))
    assert not M.head_matches("sofa", _ref("chair"))
    assert not M.head_matches("coffee table", _ref("table"))  # "coffee" must be among the modifiers


def test_parse_match() -> None:
    exp = [ExpectedClause("right_of", "fridge", distance_m=0.9144, frame="relative")]
    parsed = {"type": "object_to_world", "clauses": [{"predicate": "right_of", "anchor": _ref("fridge"),
                                                       "anchor2": None, "distance_m": 0.9144, "frame": "relative"}]}
    assert M.parse_match("object_to_world", exp, parsed)["ok"]
    bad = {**parsed, "clauses": [{**parsed["clauses"][0], "distance_m": 0.91}]}
    r = M.parse_match("object_to_world", exp, bad)
    assert not r["ok"] and r["failed"] == ["distance"]
    auto = {**parsed, "clauses": [{**parsed["clauses"][0], "frame": "auto"}]}
    assert M.parse_match("object_to_world", exp, auto)["failed"] == ["frame"]
    uncued = [ExpectedClause("right_of", "fridge", distance_m=0.9144)]
    assert M.parse_match("object_to_world", uncued, auto)["ok"]  # the frame is checked only when cued
    assert M.parse_match("object_to_object", exp, parsed)["failed"] == ["type"]
    assert not M.parse_match("object_to_world", exp, None)["ok"]
    # two clauses in either order; relations reported apart
    two = [ExpectedClause("left_of", "microwave", distance_m=None), ExpectedClause("near", "sink")]
    p2 = {"type": "object_to_world", "clauses": [
        {"predicate": "near", "anchor": _ref("sink"), "anchor2": None, "distance_m": None, "frame": "auto"},
        {"predicate": "left_of", "anchor": _ref("microwave"), "anchor2": None, "distance_m": None, "frame": "auto"}]}
    r2 = M.parse_match("object_to_world", two, p2)
    assert r2["ok"] and r2["perm"] == [1, 0]
    rel = [ExpectedClause("near", "chair", relation=["near", "desk"])]
    p3 = {"type": "object_to_world", "clauses": [{"predicate": "near", "anchor": _ref("chair", rels=[
        {"predicate": "near", "anchor": _ref("desk")}]), "anchor2": None, "distance_m": None, "frame": "auto"}]}
    assert M.parse_match("object_to_world", rel, p3)["relation"] is True


def test_summarize_and_targets() -> None:
    rows = [{"parse_ok": True, "anchor_ok": True, "ow": 0.0, "oo": 0.0, "yaw": 0.0, "pitch": 0.0, "success": True,
             "latency_ms": 10.0},
            {"parse_ok": False, "anchor_ok": True, "ow": 0.4, "oo": 0.2, "yaw": 2.0, "pitch": None, "success": False,
             "latency_ms": 30.0},
            {"parse_ok": True, "anchor_ok": None, "ow": None, "success": False, "latency_ms": 20.0}]
    s = M.summarize(rows)
    assert s["n"] == 3 and s["parse_acc"] == pytest.approx(2 / 3) and s["anchor_pick_sr"] == 1.0
    assert s["ow_median_m"] == pytest.approx(0.2) and s["ow_mean_m"] == pytest.approx(0.2)
    assert s["pitch_mean_deg"] == 0.0 and s["success_rate"] == pytest.approx(1 / 3)
    assert s["latency_p50_ms"] == pytest.approx(20.0) and s["obj_sel_top2"] is None
    t = M.check_targets(s)
    assert t["parse_acc"]["pass"] is False and t["anchor_pick_sr"]["pass"] is True and t["obj_sel_top2"]["pass"] is None


def test_quotas_sum() -> None:
    for n in (1, 20, 300, 333):
        assert sum(quotas(n).values()) == n
