"""P(exists | observations): a spurious few-frame track next to a well-observed object of the same
label does not split the anchor belief; two well-observed ones still do (known answers)."""

from __future__ import annotations

import pytest

from mapg_robot.config.grounding_agent import ExistenceConfig, GroundingAgentConfig
from mapg_robot.grounding.belief import existence_probability
from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.grounding.verifier import Verifier
from mapg_robot.scenegraph.model import ObjectNode, RoomNode
from tests.test_ground_pipeline import graph_of, open_space

ROOMS = (RoomNode("kitchen_1", "kitchen", [[0, 0], [3, 0], [3, 6], [0, 6]]),
         RoomNode("bath_1", "bathroom", [[3, 0], [6, 0], [6, 6], [3, 6]]))


def node(oid: str, label: str, xy, n: int, room: str | None = None) -> ObjectNode:
    return ObjectNode(oid, {label: 1.0}, [xy[0], xy[1], 0.5], [0.5, 0.5, 1.0], observations=n, room=room)


def racks(n_real: int, n_other: int, others: int = 30):
    """Two coat racks 1.5 m apart in two rooms, a shelf and a table seen `others` times around them."""
    return graph_of(node("rack_a", "coat rack", (2.2, 2.0), n_real, "kitchen_1"),
                    node("rack_b", "coat rack", (3.7, 2.0), n_other, "bath_1"),
                    node("shelf_1", "shelf", (1.0, 4.5), others, "kitchen_1"),
                    node("table_1", "table", (3.0, 3.5), others, "kitchen_1"),
                    node("sink_1", "sink", (5.0, 1.0), others, "bath_1"), rooms=ROOMS)


RACK = Referent("the coat rack", "coat rack", [], [])


@pytest.fixture(scope="module")
def agent() -> GroundingAgent:
    return GroundingAgent()


def test_existence_probability_known_answers() -> None:
    # real: NegBinomial(mean E, shape 2), spurious: Geometric(mean 1.5), both given n >= 1, prior 0.8
    assert existence_probability(0, 30) == 1.0  # no count (ground truth, Hydra): fully observed
    assert existence_probability(2, 18) == pytest.approx(0.306, abs=1e-3)
    assert existence_probability(2, 30) == pytest.approx(0.157, abs=1e-3)
    assert existence_probability(5, 18) == pytest.approx(0.946, abs=1e-3)
    assert existence_probability(40, 30) > 0.999999 and existence_probability(113, 30) > 0.999999
    # a place seen rarely: few views are no evidence against the object
    assert existence_probability(2, 3) == pytest.approx(0.787, abs=1e-3)
    # monotone in n, and in how often the place should have been seen
    ps = [existence_probability(n, 20) for n in range(1, 12)]
    assert ps == sorted(ps)
    assert existence_probability(2, 10) > existence_probability(2, 20) > existence_probability(2, 60)


def test_spurious_twin_does_not_split_the_belief(agent) -> None:
    g = racks(113, 2)
    b = agent.resolve(RACK, g)
    # rack_b's neighbours were seen 113, 30, 30 times: E = 30, P(exists | 2) = 0.157
    assert b.breakdown["rack_a"].exists > 0.999999
    assert b.breakdown["rack_b"].exists == pytest.approx(0.157, abs=1e-3)
    assert b.top == "rack_a" and b.top_prob > 0.85  # 1 / (1 + 0.157), the observation salience on top
    assert any("rack_b discounted for little evidence: seen in 2 frames where objects around it were seen ~30 "
               "times (P(exists) 0.16)" in n for n in b.notes)
    assert b.to_json()["breakdown"]["rack_b"]["exists"] == pytest.approx(0.157, abs=1e-3)
    checks, q = Verifier().check_referent("clauses[0].anchor", RACK, b, g)
    assert q is None and all(c.passed for c in checks)


def test_two_well_observed_twins_are_still_asked_about(agent) -> None:
    g = racks(40, 60)
    b = agent.resolve(RACK, g)
    assert min(s.exists for s in b.breakdown.values()) > 0.999
    assert not any("little evidence" in n for n in b.notes)
    _, q = Verifier().check_referent("clauses[0].anchor", RACK, b, g)
    assert q is not None and q.kind == "ambiguous_anchor" and q.question.startswith("There are 2 coat racks")


def test_without_counts_nothing_changes(agent) -> None:
    g = racks(0, 0, others=0)  # ground truth / Hydra: no observation counts
    b = agent.resolve(RACK, g)
    assert all(s.exists == 1.0 for s in b.breakdown.values())
    assert abs(b.prob("rack_a") - b.prob("rack_b")) < 1e-9
    _, q = Verifier().check_referent("clauses[0].anchor", RACK, b, g)
    assert q is not None and q.kind == "ambiguous_anchor"


def test_a_rarely_seen_place_is_no_evidence_against(agent) -> None:
    # everything around was seen about as rarely: two views are what a real object there gets
    g = racks(3, 2, others=2)
    b = agent.resolve(RACK, g)
    assert min(s.exists for s in b.breakdown.values()) > 0.7
    _, q = Verifier().check_referent("clauses[0].anchor", RACK, b, g)
    assert q is not None and q.kind == "ambiguous_anchor"


def test_existence_can_be_switched_off() -> None:
    off = GroundingAgent(GroundingAgentConfig(existence=ExistenceConfig(enabled=False)))
    b = off.resolve(RACK, racks(113, 2))
    assert all(s.exists == 1.0 for s in b.breakdown.values()) and b.top_prob < 0.6


def test_the_bench_motion_command_is_grounded() -> None:
    from mapg_robot.grounding.pipeline import Grounder

    g = racks(113, 2)
    res = Grounder().ground("Where's the spot halfway between that shelf and the coat rack?", g, open_space(g),
                            (1.0, 1.0, 0.0))
    assert res.status == "grounded", res.clarification
    assert res.beliefs["clauses[0].anchor2"].top == "rack_a"


def test_the_memo_follows_the_graph() -> None:
    agent = GroundingAgent()
    g = racks(113, 2)
    assert agent.resolve(RACK, g).breakdown["rack_b"].exists == pytest.approx(0.157, abs=1e-3)
    assert agent.resolve(RACK, g).breakdown["rack_b"].exists == pytest.approx(0.157, abs=1e-3)  # memo
    g.objects["rack_b"].observations = 60  # a changed count is a changed graph: computed again
    b = agent.resolve(RACK, g)
    assert b.breakdown["rack_b"].exists > 0.999
    _, q = Verifier().check_referent("clauses[0].anchor", RACK, b, g)
    assert q is not None and q.kind == "ambiguous_anchor"
