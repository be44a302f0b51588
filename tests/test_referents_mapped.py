"""Referents on mapped scene graphs: label vote shares as evidence, compound labels, unseen colours."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.label_belief import expected_label_score, label_posterior, likely_labels
from mapg_robot.grounding.pipeline import Grounder
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def node(oid, labels, x, obs=17, attrs=None, syn=()):
    return ObjectNode(oid, labels, [x, 3.0, 0.45], [0.6, 0.6, 0.9], 0.0, True, synonyms=list(syn),
                      attributes=attrs or {}, observations=obs)


def graph(*nodes) -> SceneGraph:
    g = SceneGraph()
    for n in nodes:
        g.add_object(n)
    return g


def test_vote_shares_become_a_sharp_posterior_with_views():
    shares = {"chair": 0.63, "armchair": 0.36, "stool": 0.01}
    p = label_posterior(shares, 17, vote_nats=0.8, vote_cap=10)
    # log P = log s + 0.8 * 10 * s: chair vs armchair = log(0.63/0.36) + 8 * 0.27 = 2.72 nats
    assert p["chair"] / p["armchair"] == pytest.approx(np.exp(np.log(0.63 / 0.36) + 8 * 0.27), rel=1e-6)
    assert sum(p.values()) == pytest.approx(1.0)
    assert label_posterior(shares, 0) == pytest.approx(shares, abs=1e-9)  # no views: the shares themselves
    assert label_posterior({"sofa": 1.0}, 3) == {"sofa": 1.0}
    assert likely_labels(p) == ["chair"] and likely_labels(label_posterior(shares, 0)) == ["chair", "armchair"]


def test_expected_similarity_over_the_labels():
    s, tier = expected_label_score("armchair", {"armchair": 0.25, "chair": 0.75}, "chair")
    assert tier in ("kind", "wordnet", "exact") and 0.25 < s < 0.25 + 0.75 * 0.8
    assert expected_label_score("chair", {"chair": 1.0}, "chair") == (1.0, "exact")


def test_a_chair_some_views_called_an_armchair_is_not_a_second_armchair():
    g = graph(node("armchair_0", {"armchair": 0.83, "chair": 0.05, "2 seater sofa": 0.12}, 1.0, obs=24),
              *[node(f"chair_{i}", {"chair": 0.6, "armchair": 0.38, "stool": 0.02}, 3.0 + i, obs=16) for i in range(4)])
    b = GroundingAgent().resolve(Referent("the armchair", "armchair"), g)
    assert b.top == "armchair_0" and b.top_prob > 0.9
    b = GroundingAgent().resolve(Referent("the chair", "chair"), g)
    assert b.top.startswith("chair_")


def test_a_compound_label_uses_up_its_words():
    two = node("2_seater_sofa_0", {"2 seater sofa": 0.77, "sofa": 0.13, "armchair": 0.10}, 1.0,
               syn=["loveseat", "sofa"])
    big = node("sofa_0", {"sofa": 0.59, "2 seater sofa": 0.36, "armchair": 0.05}, 5.0, syn=["couch"])
    b = GroundingAgent().resolve(Referent("the 2 seater sofa", "sofa", attributes=["2 seater"]), graph(two, big))
    assert b.top == "2_seater_sofa_0" and b.top_prob > 0.95
    b = GroundingAgent().resolve(Referent("the sofa", "sofa"), graph(two, big))
    assert b.top == "sofa_0"


def test_an_unseen_colour_is_no_mismatch_and_the_question_says_why():
    g = graph(node("bookshelf_0", {"bookshelf": 1.0}, 1.0), node("bookshelf_1", {"bookshelf": 1.0}, 6.0))
    res = Grounder().ground("go to the brown bookshelf", g)
    assert res.status == "clarification" and res.clarification_kind == "ambiguous_anchor"
    assert res.clarification.startswith("The map does not know their colours, so 'brown' does not tell them apart")
    assert res.beliefs["clauses[0].anchor"].unobserved == ["brown"]
    # one colour known, the other not: the known brown one wins; the unknown one is not "not brown"
    g = graph(node("bookshelf_0", {"bookshelf": 1.0}, 1.0, attrs={"color": "brown"}),
              node("bookshelf_1", {"bookshelf": 1.0}, 6.0))
    b = GroundingAgent().resolve(Referent("the brown bookshelf", "bookshelf", attributes=["brown"]), g)
    assert b.top == "bookshelf_0" and b.breakdown["bookshelf_1"].attributes_observed == 1.0
    g = graph(node("bookshelf_1", {"bookshelf": 1.0}, 6.0), node("lamp_0", {"lamp": 1.0}, 2.0, attrs={"color": "red"}))
    res = Grounder().ground("go 1 m in front of the brown bookshelf", g)
    assert res.status == "grounded"  # its colour is unknown, not wrong: no "there is no brown bookshelf"


def test_colour_votes_are_a_distribution_not_only_their_winner():
    """A black floor lamp whose views were 51 % white (the wall behind it) and 40 % black is the
    black lamp, not a mismatch like the yellow one; a chair seen brown, white and grey (no majority,
    so no "color") is no blue chair."""
    from mapg_robot.grounding.colour_votes import colour_factor, colour_votes

    black_seen_white = node("lamp_1", {"lamp": 1.0}, 1.0, attrs={"color": "white", "color_confidence": "0.51",
                                                                  "color_votes": "white:0.51,black:0.40,grey:0.09"})
    yellow = node("lamp_0", {"lamp": 1.0}, 4.0, attrs={"color": "yellow", "color_confidence": "0.64",
                                                       "color_votes": "yellow:0.64,white:0.36"})
    b = GroundingAgent().resolve(Referent("the black lamp", "lamp", ["black"]), graph(black_seen_white, yellow))
    assert b.top == "lamp_1" and b.top_prob > 0.9
    assert colour_votes(black_seen_white.attributes) == {"white": 0.51, "black": 0.40, "grey": 0.09}
    assert colour_votes({"color_votes": "nonsense,:0.3,red:x,blue:0.5"}) == {"blue": 0.5}
    assert colour_factor("black", "white", {"white": 0.51, "black": 0.40, "grey": 0.09}) == pytest.approx(
        0.40 + 0.51 * 0.0 + 0.09 * __import__("mapg_robot.grounding.lexical", fromlist=["x"]).color_similarity(
            "black", "grey"), abs=0.02)
    assert colour_factor("black", None, {}) == 0.5  # nothing seen: neutral
    mixed = node("chair_0", {"chair": 1.0}, 1.0, attrs={"color_votes": "brown:0.45,white:0.35,grey:0.20"})
    blue = node("chair_1", {"chair": 1.0}, 4.0, attrs={"color": "blue", "color_confidence": "0.90",
                                                       "color_votes": "blue:0.90,grey:0.10"})
    b = GroundingAgent().resolve(Referent("the blue chair", "chair", ["blue"]), graph(mixed, blue))
    assert b.top == "chair_1" and b.top_prob > 0.9 and not b.unobserved
    # the votes are no word of the object: "white" does not match them as a free attribute
    from mapg_robot.config.grounding_agent import GroundingAgentConfig
    from mapg_robot.grounding.referent_context import GraphContext

    ctx = GraphContext(graph(mixed), None, GroundingAgentConfig())
    assert not any(":" in t for t in ctx.node_texts(0))
