"""The goal follows the anchor belief (grounding/belief_keep.py, density.py, verifier.py).

Free space and a peakier kernel may say where around an anchor the goal lies, not which anchor the
speaker named: answers computed from the geometry of hand-made scenes (open floor, wall rectangles).
"""

from __future__ import annotations

import numpy as np

from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.goals import select_goals
from mapg_robot.grounding.verifier import Verifier
from mapg_robot.scenegraph.model import RoomNode
from tests.test_ground_pipeline import graph_of, obj, open_space


def ref(text: str, head: str) -> Referent:
    return Referent(text, head)


def _checks(d, sel, c) -> dict:
    return {ch.name: ch for ch in Verifier().check_goal(d, sel, [c], require_nav=False)}


def test_a_narrow_kernel_does_not_take_the_goal_from_the_likelier_anchor() -> None:
    """'near the sofa', 0.7 on a 2.6 m sofa and 0.3 on a 0.5 m one: the small box's ring is peakier, and the
    plain mixture's mode lies by it (x = 9.75); the goal stays by the likely sofa (1 m off its +x face)."""
    g = graph_of(obj("sofa_1", "sofa", [3, 6, 0.4], [2.6, 1.0, 0.8]), obj("sofa_2", "sofa", [9, 6, 0.4], [0.5, 0.5, 0.8]))
    fs = open_space(g)
    c = Clause("near", ref("the sofa", "sofa"))
    rc = [ResolvedClause(c, {"sofa_1": 0.7, "sofa_2": 0.3})]
    plain = SpatialAgent().density(rc, g, fs, (6, 1, 1.57), follow_belief=False)
    assert np.hypot(*(select_goals(plain, fs).goal.xyz[:2] - [9, 6])) < 1.2  # the mixture's mode: the small sofa
    d = SpatialAgent().density(rc, g, fs, (6, 1, 1.57))
    goal = select_goals(d, fs).goal.xyz
    box = g.objects["sofa_1"]
    gap = max(abs(goal[0] - 3) - 1.3, abs(goal[1] - 6) - 0.5)  # distance beyond sofa_1's box (axis-aligned)
    assert 0.3 <= gap <= 1.1 and box.center[0] - 3 < goal[0] < 9 - 1.0
    cand = d.clauses[0].candidates[0]
    assert cand["anchor_id"] == "sofa_1" and cand["overruled"]["anchor_id"] == "sofa_2" and cand["overruled"]["at_peak"]
    kept = _checks(d, select_goals(d, fs), c)["anchor_kept"]
    assert kept.passed and "sofa_1 kept over sofa_2" in kept.detail
    # a belief that its own kernel's mass already wins by is left to the mixture (nothing to overrule)
    d8 = SpatialAgent().density([ResolvedClause(c, {"sofa_1": 0.8, "sofa_2": 0.2})], g, fs, (6, 1, 1.57))
    assert len(d8.clauses[0].candidates) == 2 and "overruled" not in d8.clauses[0].candidates[0]


def test_free_space_does_not_move_the_goal_to_a_less_likely_anchor() -> None:
    """'1 m in front of the crate', 0.8 on crate_1 whose front is walled up to 4.45 m (its kernel peaks at 4.3,
    σ 0.1 m: ~4 % of it is free): the plain mixture sends the goal to crate_2's front (10.3, 5); the goal stays
    in front of crate_1, on the free floor just past the wall."""
    g = graph_of(obj("crate_1", "crate", [3, 5, 0.4], [0.6, 0.6, 0.8]), obj("crate_2", "crate", [9, 5, 0.4], [0.6, 0.6, 0.8]))
    fs = open_space(g, walls=[(3.35, 4.45, 3.0, 7.0)])
    c = Clause("in_front_of", ref("the crate", "crate"), distance_m=1.0, frame="intrinsic")
    rc = [ResolvedClause(c, {"crate_1": 0.8, "crate_2": 0.2})]
    plain = SpatialAgent().density(rc, g, fs, follow_belief=False)
    assert np.hypot(*(select_goals(plain, fs).goal.xyz[:2] - [10.3, 5.0])) < 0.1
    d = SpatialAgent().density(rc, g, fs)
    sel = select_goals(d, fs)
    assert 4.45 <= sel.goal.xyz[0] <= 4.7 and abs(sel.goal.xyz[1] - 5.0) < 0.2
    checks = _checks(d, sel, c)
    assert checks["anchor_kept"].passed and not checks["anchor_kept"].hard
    assert d.clauses[0].pruned == ["crate_2"]


def test_a_walled_in_reading_of_the_likely_anchor_asks_instead_of_switching() -> None:
    """Everything in front of crate_1 is wall: only crate_2 (belief 0.2) would fit. The goal does not go
    there; the kept anchor's check fails hard, so the Grounder asks, and no retry tries the next anchor
    of a belief the referent checks took as decided (0.8, margin 0.6); a split one (0.5 / 0.4) still does."""
    g = graph_of(obj("crate_1", "crate", [3, 5, 0.4], [0.6, 0.6, 0.8]), obj("crate_2", "crate", [9, 5, 0.4], [0.6, 0.6, 0.8]))
    fs = open_space(g, walls=[(3.35, 5.0, 3.0, 7.0)])
    c = Clause("in_front_of", ref("the crate", "crate"), distance_m=1.0, frame="intrinsic")
    d = SpatialAgent().density([ResolvedClause(c, {"crate_1": 0.8, "crate_2": 0.2})], g, fs)
    sel = select_goals(d, fs)
    assert sel.goal is None or sel.goal.xyz[0] < 6.0  # never by crate_2
    checks = Verifier().check_goal(d, sel, [c], require_nav=False)
    hard = [ch for ch in checks if not ch.passed and ch.hard]
    assert hard and (hard[0].name == "density_nonempty" or
                     (hard[0].name == "anchor_kept" and "only crate_2 would fit" in hard[0].detail))
    decided = Belief(c.anchor, candidates=[("crate_1", 0.8), ("crate_2", 0.2)], margin=0.6)
    assert "next_anchor" not in [p.kind for p in Verifier().plan_retries(checks, d, [c], [decided], set())]
    split = Belief(c.anchor, candidates=[("crate_1", 0.5), ("crate_2", 0.4)], margin=0.1)
    assert "next_anchor" in [p.kind for p in Verifier().plan_retries(checks, d, [c], [split], set())]


def test_the_other_clauses_still_choose_between_anchors() -> None:
    """'left of the chair and in the kitchen', 0.7 on a chair in the office and 0.3 on one in the kitchen:
    the clauses together favour the kitchen's chair, so the mixture's choice stands (no overrule)."""
    rooms = (RoomNode("kitchen_1", "kitchen", [[0, 0], [6, 0], [6, 12], [0, 12]]),
             RoomNode("office_1", "office", [[6, 0], [12, 0], [12, 12], [6, 12]]))
    g = graph_of(obj("chair_1", "chair", [9, 6, 0.4], [0.5, 0.5, 0.9]), obj("chair_2", "chair", [3, 6, 0.4], [0.5, 0.5, 0.9]),
                 rooms=rooms)
    fs = open_space(g)
    left = Clause("left_of", ref("the chair", "chair"), distance_m=1.0, frame="relative")
    inside = Clause("in", ref("the kitchen", "kitchen"))
    d = SpatialAgent().density([ResolvedClause(left, {"chair_1": 0.7, "chair_2": 0.3}),
                                ResolvedClause(inside, "kitchen_1")], g, fs, (6, 1, 1.57))
    goal = select_goals(d, fs).goal.xyz
    assert goal[0] < 6.0 and np.hypot(goal[0] - 3, goal[1] - 6) < 1.6
    assert all("overruled" not in k for k in d.clauses[0].candidates)
