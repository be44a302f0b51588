"""The fine-label posterior of broad labels (grounding/fine_posterior.py) and frontless classes
(grounding/infer_front.py): known answers on hand-made Hydra-style boxes."""

from __future__ import annotations

import numpy as np

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.fine_posterior import naming_likelihood, posterior
from mapg_robot.grounding.infer_front import frontless_probability
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    for oid, label, xy, size in (("O0", "table", (0.0, 0.0), (1.6, 0.9, 0.75)),       # a dining table
                                 ("O1", "storage", (3.0, 0.0), (1.2, 0.5, 0.9)),      # a dresser
                                 ("O2", "storage", (6.0, 0.0), (0.45, 0.4, 0.55)),    # a nightstand
                                 ("O3", "table", (0.0, 3.0), (1.4, 0.7, 0.75))):      # a desk
        g.add_object(ObjectNode(oid, {label: 1.0}, [xy[0], xy[1], size[2] / 2], list(size)))
    return g


def test_posterior_sums_to_one_and_prefers_the_fitting_class() -> None:
    p = posterior("storage", np.array([0.6, 1.2, 2.0]))
    assert abs(sum(p.values()) - 1.0) < 1e-9
    assert max(p, key=p.get) in ("wardrobe", "closet")
    assert posterior("plant", np.array([0.4, 0.4, 0.8])) == {}  # a label without member classes


def test_a_dresser_is_the_dresser_sized_storage_box_not_a_table() -> None:
    # "dresser" is a WordNet is-a match of "table" (dressing table) above its coarse match of "storage"
    b = GroundingAgent().resolve(Referent("the dresser", "dresser"), _graph())
    assert b.top == "O1", (b.candidates, b.notes)
    assert any("fine-label posterior" in n for n in b.notes)


def test_naming_likelihood_orders_the_boxes() -> None:
    dresser, stand = np.array([1.2, 0.5, 0.9]), np.array([0.45, 0.4, 0.55])
    assert naming_likelihood("nightstand", "storage", stand) > naming_likelihood("nightstand", "storage", dresser)
    assert naming_likelihood("nightstand", "plant", stand) is None


def test_frontless_classes() -> None:
    assert frontless_probability("plant", np.array([0.4, 0.4, 0.8])) == 1.0
    assert frontless_probability("storage", np.array([0.6, 1.2, 2.0])) < 0.1
    assert frontless_probability("box", np.array([0.35, 0.4, 0.6])) > 0.5
    assert frontless_probability("sofa", np.array([0.9, 2.0, 0.85])) == 0.0


def test_a_neighbour_that_is_a_usual_companion_is_evidence() -> None:
    # two storage boxes of one size (a nightstand's, or a small cabinet's); only one stands beside the bed
    g = SceneGraph()
    for oid, label, xy, size in (("B", "bed", (0.0, 0.0), (2.0, 1.5, 0.6)),
                                 ("S1", "storage", (0.75, 1.1), (0.45, 0.45, 0.6)),
                                 ("S2", "storage", (5.0, 3.0), (0.45, 0.45, 0.6))):
        g.add_object(ObjectNode(oid, {label: 1.0}, [xy[0], xy[1], size[2] / 2], list(size)))
    b = GroundingAgent().resolve(Referent("the nightstand", "nightstand"), g)
    assert b.top == "S1" and b.prob("S1") > b.prob("S2") + 0.05, (b.candidates, b.notes)


def test_the_room_a_box_stands_in_is_evidence() -> None:
    from mapg_robot.grounding.context_prior import room_factors

    f = room_factors(["washing machine", "dishwasher", "oven"], "bathroom")
    assert f[0] > f[1] == f[2] == 1.0
    assert (room_factors(["washing machine"], None) == 1.0).all()


def test_a_sanitary_box_in_a_kitchen_is_more_likely_its_sink_than_a_toilet() -> None:
    """Sinks stand in kitchens as well as bathrooms: in a kitchen the sink outweighs a toilet of the same
    box (a bathroom boosts every sanitary class alike, so there the box's size alone decides)."""
    box = np.array([0.55, 0.6, 0.8])
    kitchen, bathroom = posterior("sanitary", box, room="kitchen"), posterior("sanitary", box, room="bathroom")
    assert kitchen["toilet"] < 0.75 * bathroom["toilet"] and kitchen["sink"] > bathroom["sink"]


def test_attribute_words_that_name_a_member_class_are_the_head() -> None:
    from mapg_robot.grounding.fine_posterior import compound_head

    assert compound_head("sofa", ["l shaped"], ["seating", "table"]) == "l shaped sofa"
    assert compound_head("sofa", ["red"], ["seating"]) == "sofa"


def test_the_naming_likelihoods_are_kept_per_graph_and_give_the_same_belief() -> None:
    agent, g = GroundingAgent(), _graph()
    first = agent.resolve(Referent("the dresser", "dresser"), g)
    memo = agent.contexts.arrays(g).fine_memo
    assert memo and all(k[0] == "dresser" for k in memo)
    again = agent.resolve(Referent("the dresser", "dresser"), g)
    assert again.candidates == first.candidates
    g.objects["O1"].size[:] = [0.45, 0.4, 0.55]  # edited in place: other arrays, no stale m(node)
    assert agent.contexts.arrays(g).fine_memo == {}


def test_neighbours_are_read_from_a_turned_box_footprint_in_the_map() -> None:
    # a bed turned by 90 degrees (2.0 m along the map's y): a storage box 0.7 m off its end is beside it,
    # one 0.95 m off its side is not; read with its sizes as map extents the two swapped
    import math

    g = SceneGraph()
    g.add_object(ObjectNode("B", {"bed": 1.0}, [0.0, 0.0, 0.3], [2.0, 1.5, 0.6], math.pi / 2))
    for oid, xy in (("S1", (0.0, 1.925)), ("S2", (1.925, 0.0))):
        g.add_object(ObjectNode(oid, {"storage": 1.0}, [xy[0], xy[1], 0.3], [0.45, 0.45, 0.6]))
    b = GroundingAgent().resolve(Referent("the nightstand", "nightstand"), g)
    assert b.top == "S1" and b.prob("S1") > b.prob("S2") + 0.05, (b.candidates, b.notes)
