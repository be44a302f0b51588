"""Referents on Hydra-style boxes (coarse labels, axis-aligned boxes, no colours): known answers for the
fine posterior's yaw model and unique-referent odds (grounding/fine_posterior.py) and the Verifier's size
twins and unobserved distinguishing words (grounding/verifier.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.clauses import Referent, Relation
from mapg_robot.grounding import fine_posterior
from mapg_robot.grounding.fine_posterior import posterior
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.grounding.verifier import Verifier
from tests.test_ground_pipeline import graph_of, obj


@pytest.fixture(scope="module")
def agent() -> GroundingAgent:
    return GroundingAgent()


def _ask(agent: GroundingAgent, g, text: str, head: str, attrs=(), rels=()):
    r = Referent(text, head, list(attrs), list(rels))
    b = agent.resolve(r, g)
    checks, q = Verifier().check_referent("k", r, b, g)
    return b, {c.name: c for c in checks}, q


def test_an_axis_aligned_box_of_a_turned_armchair_is_an_armchair(monkeypatch) -> None:
    # an armchair 0.85 m wide turned 40 deg has a 1.2 x 1.2 m axis-aligned box: no sofa is that square
    box = np.array([1.2, 1.19, 0.87])
    p = posterior("seating", box)
    assert max(p, key=p.get) in ("armchair", "recliner")
    monkeypatch.setattr(fine_posterior, "SQUARE_P", 1.0)  # every object square to its box: a loveseat fits better
    square = posterior("seating", box)
    assert square["loveseat"] > p["loveseat"] and square["armchair"] < p["armchair"]


def test_two_armchairs_one_turned_are_two_armchairs(agent) -> None:
    g = graph_of(obj("O1", "seating", [1, 1, 0.45], [0.92, 0.99, 0.96], front=False),
                 obj("O2", "seating", [5, 1, 0.45], [1.23, 1.19, 0.86], front=False),
                 obj("O3", "seating", [5, 5, 0.45], [0.55, 0.45, 0.9], front=False))
    b, _, q = _ask(agent, g, "the armchair", "armchair")
    assert q is not None and q.kind == "ambiguous_anchor" and {"O1", "O2"} <= {o["id"] for o in q.options}


def test_one_stool_box_outweighs_five_chair_boxes(agent) -> None:
    # each chair is a little like a (bar) stool; "the stool" names one object, the stool-sized one
    chairs = [obj(f"C{k}", "seating", [2 + k, 4, 0.45], [0.5, 0.47, 0.93], front=False) for k in range(5)]
    g = graph_of(obj("S", "seating", [1, 1, 0.2], [0.45, 0.41, 0.43], front=False), *chairs)
    b, _, q = _ask(agent, g, "the stool", "stool")
    assert b.top == "S" and q is None, (b.candidates[:3], q)


def test_boxes_of_one_label_and_one_size_are_asked_about(agent) -> None:
    # a dishwasher's box and an oven's: the label and the size cannot tell them apart
    g = graph_of(obj("A1", "appliance", [1, 1, 0.43], [0.6, 0.61, 0.85], front=False),
                 obj("A2", "appliance", [6, 1, 0.45], [0.62, 0.6, 0.9], front=False),
                 obj("A3", "appliance", [9, 9, 0.9], [0.7, 0.7, 1.85], front=False),
                 obj("K", "sanitary", [1, 2, 0.45], [0.8, 0.55, 0.9], front=False))
    b, checks, q = _ask(agent, g, "the dishwasher", "dishwasher")
    assert q is not None and q.kind == "ambiguous_anchor" and not checks["anchor_distinct"].passed
    assert {o["id"] for o in q.options} >= {"A1", "A2"}
    # words that may tell them apart ("near the sink") leave the decision to the belief
    rel = Relation("near", Referent("the sink", "sink"))
    _, checks, _ = _ask(agent, g, "the dishwasher near the sink", "dishwasher", rels=[rel])
    assert "anchor_distinct" not in checks


def test_a_colour_the_map_does_not_know_that_tells_sofas_apart_is_asked(agent) -> None:
    g = graph_of(obj("S3", "seating", [1, 1, 0.45], [0.9, 2.07, 0.89], front=False),
                 obj("S2", "seating", [5, 1, 0.45], [0.9, 1.38, 0.87], front=False))
    b, checks, q = _ask(agent, g, "the grey sofa", "sofa", attrs=["grey"])
    assert q is not None and q.kind == "ambiguous_anchor" and not checks["attributes_observed"].passed
    assert "does not know their colours" in q.question
    _, checks, q = _ask(agent, g, "the sofa", "sofa")  # without the colour: the sofa-sized box
    assert "attributes_observed" not in checks


def test_a_subclass_head_is_told_apart_by_the_box_size_among_boxes_of_its_class(agent) -> None:
    # three "lamp" boxes (Hydra's lamp class holds floor and table lamps): the lexicon calls a floor lamp a
    # synonym of "lamp", yet only the 1.7 m box is a floor lamp's size; "the floor lamp" names that one
    g = graph_of(obj("L1", "lamp", [1, 1, 0.85], [0.38, 0.3, 1.74], front=False),
                 obj("L2", "lamp", [5, 1, 0.9], [0.19, 0.22, 0.45], front=False),
                 obj("L3", "lamp", [5, 5, 0.9], [0.25, 0.26, 0.47], front=False))
    b, _, q = _ask(agent, g, "the floor lamp", "floor lamp")
    assert b.top == "L1" and b.top_prob >= 0.7 and q is None, (b.candidates, q)
    b, _, q = _ask(agent, g, "the standing lamp", "standing lamp")
    assert b.top == "L1" and q is None
    b, _, q = _ask(agent, g, "the lamp", "lamp")  # the class itself: no size says which
    assert q is not None and q.kind == "ambiguous_anchor"


def test_another_name_of_a_class_names_it_as_well(agent) -> None:
    # "desk chair" is the lexicon's synonym of "office chair" (no size of its own): a box names it as it names
    # "office chair", not at a synonym's discount; a class with two names (sofa / couch) has one class's prior
    box = np.array([0.57, 0.71, 1.07])
    assert fine_posterior.naming_likelihood("desk chair", "seating", box) == \
        pytest.approx(fine_posterior.naming_likelihood("office chair", "seating", box))
    chairs = [obj(f"C{k}", "seating", [2 + k, 4, 0.45], [0.46, 0.46, 0.93], front=False) for k in range(4)]
    g = graph_of(obj("O", "seating", [1, 1, 0.5], box, front=False),
                 obj("A", "seating", [8, 1, 0.45], [0.95, 1.05, 0.85], front=False), *chairs)
    desk, office = _ask(agent, g, "the desk chair", "desk chair")[0], _ask(agent, g, "the office chair", "office chair")[0]
    assert [c for c, _ in desk.candidates] == [c for c, _ in office.candidates]
    assert np.allclose([p for _, p in desk.candidates], [p for _, p in office.candidates])
    sofa_box = np.array([2.1, 0.9, 0.86])
    p = posterior("seating", sofa_box)
    names, typ = fine_posterior.members("seating")
    ll = dict(zip(names, fine_posterior.size_loglik(sofa_box, typ)))
    assert (p["sofa"] + p["couch"]) / p["armchair"] == pytest.approx(np.exp(ll["sofa"] - ll["armchair"]), rel=1e-6)
