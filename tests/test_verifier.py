"""The Verifier alone: referent checks and questions, goal checks, retry plans, phrasing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.grounding import VerifierConfig
from mapg_robot.grounding.clauses import Clause, Referent, Relation
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.goals import select_goals
from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.grounding.verifier import Verifier, plural
from mapg_robot.scenegraph.model import RoomNode
from tests.test_ground_pipeline import graph_of, obj, open_space


def ref(text: str, head: str, attrs=(), rels=()) -> Referent:
    return Referent(text, head, list(attrs), list(rels))


@pytest.fixture(scope="module")
def agent() -> GroundingAgent:
    return GroundingAgent()


def test_plural() -> None:
    assert [plural(w) for w in ("chair", "bench", "box", "shelf", "trash can", "library", "toy", "glass")] == \
        ["chairs", "benches", "boxes", "shelves", "trash cans", "libraries", "toys", "glasses"]


def test_describe_by_label_colour_room() -> None:
    rooms = (RoomNode("kitchen_1", "kitchen", [[0, 0], [5, 0], [5, 5], [0, 5]]),
             RoomNode("office_1", "office", [[5, 0], [10, 0], [10, 5], [5, 5]]))
    g = graph_of(obj("a", "chair", [1, 1, 0.4], [0.5, 0.5, 0.9], color="red", room="kitchen_1"),
                 obj("b", "chair", [2, 1, 0.4], [0.5, 0.5, 0.9], color="blue", room="kitchen_1"),
                 obj("c", "chair", [7, 1, 0.4], [0.5, 0.5, 0.9], color="red", room="office_1"),
                 obj("t", "coffee table", [2, 4, 0.2], [1, 0.6, 0.4], room="kitchen_1"),
                 obj("d", "desk", [8, 4, 0.4], [1.2, 0.6, 0.8], room="office_1"), rooms=rooms)
    v = Verifier()
    assert v.describe(["a", "b", "c"], g) == ["the red one in the kitchen", "the blue one", "the one in the office"]
    assert v.describe(["t", "d"], g) == ["the coffee table", "the desk"]
    # nothing tells them apart: positions
    g2 = graph_of(obj("x", "box", [1, 1, 0.2], [0.3, 0.3, 0.3]), obj("y", "box", [3, 1, 0.2], [0.3, 0.3, 0.3]))
    assert v.describe(["x", "y"], g2) == ["the one at (1.0, 1.0)", "the one at (3.0, 1.0)"]


def test_check_referent_outcomes(agent) -> None:
    g = graph_of(obj("chair_1", "chair", [1, 1, 0.4], [0.5, 0.5, 0.9], color="red"),
                 obj("chair_2", "chair", [4, 1, 0.4], [0.5, 0.5, 0.9], color="green"),
                 obj("fridge_1", "fridge", [8, 8, 0.9], [0.7, 0.7, 1.8]))
    v = Verifier()
    # confident
    r = ref("the fridge", "fridge")
    checks, q = v.check_referent("k", r, agent.resolve(r, g), g)
    assert q is None and all(c.passed for c in checks)
    # ambiguous
    r = ref("the chair", "chair")
    checks, q = v.check_referent("k", r, agent.resolve(r, g), g)
    assert q.kind == "ambiguous_anchor" and q.question == "There are 2 chairs — the red one or the green one?"
    assert not next(c for c in checks if c.name == "anchor_margin").passed
    assert sorted(o["id"] for o in q.options) == ["chair_1", "chair_2"]
    # without the confidence check (a "which chair" target) it passes
    assert v.check_referent("k", r, agent.resolve(r, g), g, confidence=False)[1] is None
    # absent
    r = ref("the oven", "oven")
    checks, q = v.check_referent("k", r, agent.resolve(r, g), g)
    assert q.kind == "absent_anchor" and q.question.startswith("There is no oven in the map")
    # an attribute nobody has
    r = ref("the purple chair", "chair", ["purple"])
    _, q = v.check_referent("k", r, agent.resolve(r, g), g)
    assert q.kind == "unsatisfied_modifier" and q.question.startswith("There is no purple chair; there are 2 chairs")
    # a modifier whose referent is absent
    r = ref("the chair near the window", "chair", rels=[Relation("near", ref("the window", "window"))])
    _, q = v.check_referent("k", r, agent.resolve(r, g), g)
    assert q.kind == "unsatisfied_modifier" and q.question.startswith("There is no window in the map")


def test_same_place_duplicates_are_not_ambiguous(agent) -> None:
    g = graph_of(obj("fridge_1", "fridge", [5, 5, 0.9], [0.7, 0.7, 1.8]),
                 obj("fridge_2", "fridge", [5.1, 5.05, 0.9], [0.7, 0.7, 1.8]))  # a duplicate detection
    r = ref("the fridge", "fridge")
    b = agent.resolve(r, g)
    assert b.margin < 0.3
    checks, q = Verifier().check_referent("k", r, b, g)
    assert q is None and "one place" in next(c for c in checks if c.name == "anchor_margin").detail
    _, q = Verifier(VerifierConfig(same_place_m=0.0)).check_referent("k", r, b, g)
    assert q is not None and q.kind == "ambiguous_anchor"


def _density(g, clause: Clause, anchor: str, fs, pose=None):
    d = SpatialAgent().density([ResolvedClause(clause, anchor)], g, fs, pose)
    return d, select_goals(d, fs, robot_pose=pose)


def test_goal_checks_and_frame_question() -> None:
    g = graph_of(obj("sofa_1", "sofa", [5, 5, 0.4], [0.9, 2.0, 0.8], yaw=0.0))  # faces +x
    fs = open_space(g)
    v = Verifier(VerifierConfig(ask_on_frame_ambiguity=True))
    c = Clause("in_front_of", ref("the sofa", "sofa"), distance_m=2.0)
    d, sel = _density(g, c, "sofa_1", fs)
    checks = {ch.name: ch for ch in v.check_goal(d, sel, [c])}
    assert checks["metric_satisfied"].passed and checks["metric_satisfied"].value == pytest.approx(2.0, abs=0.05)
    assert checks["direction_satisfied"].passed and checks["direction_satisfied"].value < 2.0
    assert checks["reachable"].passed and checks["free_mass"].passed
    # viewer east of the sofa, facing it: left (relative, auto) vs the sofa's own left differ by 180 deg
    c = Clause("left_of", ref("the sofa", "sofa"), distance_m=1.0)
    d, sel = _density(g, c, "sofa_1", fs, (9.0, 5.0, math.pi))
    fchecks, q = v.frame_question(d, [c])
    assert q is not None and q.kind == "ambiguous_frame"
    assert q.question == "'1 m to the left of the sofa' — from your view or from the sofa's own front?"
    assert not fchecks[0].passed and fchecks[0].value == pytest.approx(180.0)
    assert v.frame_question(d, [Clause("left_of", c.anchor, distance_m=1.0, frame="relative")])[1] is None
    # a goal that misses the metric and direction (measured independently of the density)
    far = type(sel.goal)(np.array([8.0, 8.0, 0.4]), 0.0, 1.0, 0.0, (0, 0))
    checks = {ch.name: ch for ch in v.check_goal(d, type(sel)(far, [far], sel.nav), [c])}
    assert not checks["metric_satisfied"].passed and not checks["direction_satisfied"].passed


def test_retry_plans() -> None:
    g = graph_of(obj("crate_1", "crate", [5, 5, 0.4], [0.6, 0.6, 0.8], yaw=math.radians(60)))
    fs = open_space(g, walls=[(4.0, 6.0, 3.0, 4.55)])
    c = Clause("right_of", ref("the crate", "crate"), distance_m=1.0)
    d, sel = _density(g, c, "crate_1", fs, (1.0, 5.0, 0.0))
    v = Verifier()
    checks = v.check_goal(d, sel, [c])
    assert any(not ch.passed for ch in checks)
    b = Belief(c.anchor, candidates=[("crate_1", 0.9), ("crate_2", 0.1)])
    plans = v.plan_retries(checks, d, [c], [b], set())
    assert plans[0].kind == "other_frame" and plans[0].params == {"frame": "intrinsic"}
    assert v.plan_retries(checks, d, [c], [b], {plans[0].key}) != plans
    # a hard failure (no goal at all) also tries wider sigma and the next anchor hypothesis
    hard = v.check_goal(None, None, [c])
    kinds = [p.kind for p in v.plan_retries(hard, d, [c], [b], set())]
    assert kinds == ["other_frame", "wider_sigma", "next_anchor"]
    assert v.plan_retries([ch for ch in checks if ch.passed], d, [c], [b], set()) == []


def test_free_space_moving_the_goal_to_another_anchor_is_said() -> None:
    """A plain mixture (follow_belief=False; the default keeps the favoured anchor, test_belief_keep.py) may
    leave the likely anchor when its kernel is walled in; the check names both, so the result carries a
    warning instead of a silent switch."""
    g = graph_of(obj("crate_1", "crate", [3, 5, 0.4], [0.6, 0.6, 0.8]), obj("crate_2", "crate", [9, 5, 0.4], [0.6, 0.6, 0.8]))
    fs = open_space(g, walls=[(3.35, 5.0, 3.0, 7.0)])  # everything in front of crate_1 (+x) is wall
    c = Clause("in_front_of", ref("the crate", "crate"), distance_m=1.0, frame="intrinsic")
    d = SpatialAgent().density([ResolvedClause(c, {"crate_1": 0.8, "crate_2": 0.2})], g, fs, follow_belief=False)
    sel = select_goals(d, fs)
    assert np.hypot(*(sel.goal.xyz[:2] - [10.3, 5.0])) < 0.1  # the goal went to crate_2 (1 m beyond its front face)
    kept = {ch.name: ch for ch in Verifier().check_goal(d, sel, [c])}["anchor_kept"]
    assert not kept.passed and not kept.hard and "from crate_1 (belief 0.80) to crate_2" in kept.detail
    d = SpatialAgent().density([ResolvedClause(c, {"crate_1": 0.8, "crate_2": 0.2})], g, open_space(g))
    assert "anchor_kept" not in {ch.name for ch in Verifier().check_goal(d, select_goals(d, open_space(g)), [c])}
