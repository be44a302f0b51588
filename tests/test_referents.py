"""Grounding Agent on hand-made scene graphs with known answers."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.config.grounding_agent import ExistenceConfig, GroundingAgentConfig
from mapg_robot.grounding import relations as rel
from mapg_robot.grounding import wordnet
from mapg_robot.grounding.clauses import Referent, Relation
from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.referents import GroundingAgent, attribute_score
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph

REPO = Path(__file__).resolve().parent.parent
SIZES = {"chair": (0.5, 0.45, 0.9), "door": (0.04, 0.9, 2.05), "fridge": (0.7, 0.7, 1.85), "bar stool": (0.4, 0.4, 0.75),
         "sofa": (0.9, 2.1, 0.85), "armchair": (0.85, 0.85, 0.9), "table": (0.9, 1.6, 0.75), "lamp": (0.25, 0.25, 0.45),
         "nightstand": (0.4, 0.45, 0.55), "office chair": (0.62, 0.62, 1.05)}


def node(oid: str, label: str, x: float, y: float, z: float | None = None, color: str | None = None,
         size: tuple[float, float, float] | None = None, **kw) -> ObjectNode:
    s = size or SIZES.get(label, (0.5, 0.5, 0.5))
    return ObjectNode(oid, {label: 1.0}, [x, y, s[2] / 2 if z is None else z], s,
                      attributes={"color": color} if color else {}, **kw)


def graph(*nodes: ObjectNode, rooms: tuple[RoomNode, ...] = ()) -> SceneGraph:
    g = SceneGraph()
    for r in rooms:
        g.add_room(r)
    for o in nodes:
        g.add_object(o)
    return g


def ref(text: str, head: str, attrs: tuple[str, ...] = (), rels: tuple[tuple[str, Referent], ...] = ()) -> Referent:
    return Referent(text, head, list(attrs), [Relation(p, r) for p, r in rels])


@pytest.fixture(scope="module")
def agent() -> GroundingAgent:
    return GroundingAgent()


def check_belief(b: Belief) -> None:
    ps = [p for _, p in b.candidates]
    assert ps == sorted(ps, reverse=True)
    assert math.isclose(sum(ps), 1.0, abs_tol=1e-9)
    assert b.entropy >= -1e-12 and 0.0 <= b.margin <= 1.0
    assert set(b.breakdown) == {i for i, _ in b.candidates}
    json.dumps(b.to_json())


def test_unique_exact_label(agent: GroundingAgent) -> None:
    g = graph(node("c1", "chair", 0, 0), node("f1", "fridge", 3, 0), node("d1", "door", 5, 0))
    b = agent.resolve(ref("the fridge", "fridge"), g)
    check_belief(b)
    assert b.top == "f1" and b.top_prob > 0.99 and b.margin > 0.99 and not b.absent
    assert b.breakdown["f1"].tier == "exact"


def test_chair_close_to_the_door_picks_the_right_one(agent: GroundingAgent) -> None:
    g = graph(node("chair_a", "chair", 0.0, 0.0), node("chair_b", "chair", 2.0, 0.0), node("chair_c", "chair", 4.0, 0.0),
              node("door_1", "door", 4.8, 0.0), node("table_1", "table", 1.0, 1.5))
    b = agent.resolve(ref("the chair close to the door", "chair", rels=(("near", ref("the door", "door")),)), g)
    check_belief(b)
    assert b.top == "chair_c" and b.top_prob > 0.8
    assert b.relations and b.relations[0].anchor is not None and b.relations[0].anchor.top == "door_1"
    assert b.breakdown["chair_c"].relations > b.breakdown.get("chair_b", b.breakdown["chair_c"]).relations * 0.999
    # without the modifier the three chairs are a tie
    plain = agent.resolve(ref("the chair", "chair"), g)
    assert plain.margin < 0.05 and len(plain.candidates) == 3


def test_fridge_in_the_kitchen(agent: GroundingAgent) -> None:
    kitchen = RoomNode("kitchen_1", "kitchen", [[0, 0], [4, 0], [4, 4], [0, 4]])
    garage = RoomNode("garage_1", "garage", [[5, 0], [9, 0], [9, 4], [5, 4]])
    g = graph(node("fridge_1", "fridge", 7, 2, room="garage_1"), node("fridge_2", "fridge", 1, 1, room="kitchen_1"),
              rooms=(kitchen, garage))
    b = agent.resolve(ref("the fridge in the kitchen", "fridge", rels=(("in", ref("the kitchen", "kitchen")),)), g)
    check_belief(b)
    assert b.top == "fridge_2" and b.top_prob > 0.95
    inner = b.relations[0].anchor
    assert inner is not None and inner.kind == "room" and inner.top == "kitchen_1"
    room = agent.resolve(ref("the kitchen", "kitchen"), g)
    assert room.kind == "room" and room.candidates == [("kitchen_1", 1.0)]
    assert agent.resolve(ref("the garage", "garage"), g).top == "garage_1"
    # rooms by polygon when objects carry no room field
    g2 = graph(node("f_a", "fridge", 7, 2), node("f_b", "fridge", 1, 1), rooms=(kitchen, garage))
    b2 = agent.resolve(ref("the fridge in the kitchen", "fridge", rels=(("in", ref("the kitchen", "kitchen")),)), g2)
    assert b2.top == "f_b"


def test_room_referent_absent_when_the_map_has_no_rooms(agent: GroundingAgent) -> None:
    b = agent.resolve(ref("the kitchen", "kitchen"), graph(node("c", "chair", 0, 0)))
    assert b.absent and b.kind == "room" and not b.candidates


def stools() -> SceneGraph:  # three bar stools in a row along y, a counter behind them
    return graph(node("stool_left", "bar stool", 3.0, 1.0), node("stool_mid", "bar stool", 3.0, 0.0),
                 node("stool_right", "bar stool", 3.0, -1.0), node("counter_1", "counter", 3.8, 0.0, size=(0.6, 3, 0.9)))


def test_bar_stool_on_the_right_relative_to_the_robot(agent: GroundingAgent) -> None:
    g = stools()
    facing = (0.0, 0.0, 0.0)  # at the origin looking along +x: -y is on the right
    for r in (ref("the bar stool on the right", "bar stool", ("on the right",)),
              ref("the bar stool on the right", "bar stool", ("right",)),
              ref("the bar stool on the right", "bar stool", rels=(("right_of", Referent("", "")),))):
        b = agent.resolve(r, g, robot_pose=facing)
        check_belief(b)
        assert b.top == "stool_right" and b.top_prob > 0.7, r
    left = agent.resolve(ref("the leftmost bar stool", "bar stool", ("leftmost",)), g, robot_pose=facing)
    assert left.top == "stool_left"
    # seen from the other side, right and left swap
    behind = agent.resolve(ref("the bar stool on the right", "bar stool", ("right",)), g, robot_pose=(6.0, 0.0, math.pi))
    assert behind.top == "stool_left"


def test_chair_left_of_the_table_relative_frame(agent: GroundingAgent) -> None:
    g = graph(node("table_1", "table", 3.0, 0.0), node("chair_n", "chair", 3.0, 1.5), node("chair_s", "chair", 3.0, -1.5))
    r = ref("the chair left of the table", "chair", rels=(("left_of", ref("the table", "table")),))
    b = agent.resolve(r, g, robot_pose=(0.0, 0.0, 0.0))  # viewer's left = +y
    assert b.top == "chair_n" and b.relations[0].frame == "relative"
    b2 = agent.resolve(r, g, robot_pose=(6.0, 0.0, math.pi))
    assert b2.top == "chair_s"


def test_salience_breaks_an_exact_tie_toward_the_nearer_object(agent: GroundingAgent) -> None:
    g = graph(node("chair_far", "chair", 8.0, 0.0), node("chair_near", "chair", 1.0, 0.0))
    b = agent.resolve(ref("the chair", "chair"), g, robot_pose=(0.0, 0.0, 0.0))
    assert b.top == "chair_near" and 0.0 < b.margin < 0.4  # a preference, still ambiguous
    assert b.breakdown["chair_near"].salience > b.breakdown["chair_far"].salience
    assert agent.resolve(ref("the chair", "chair"), g).margin < 1e-9  # no pose, no preference


def test_salience_never_overrides_a_better_label(agent: GroundingAgent) -> None:
    g = graph(node("chair_far", "chair", 9.5, 0.0), node("armchair_near", "armchair", 0.8, 0.0),
              node("office_near", "office chair", 0.0, 0.9))
    b = agent.resolve(ref("the chair", "chair"), g, robot_pose=(0.0, 0.0, 0.0))
    assert b.top == "chair_far" and b.top_prob > 0.9


def test_recency_and_observations_are_mild(agent: GroundingAgent) -> None:
    t0 = 10**18
    g = graph(node("c_old", "chair", 0, 0, last_seen_ns=t0, observations=1),
              node("c_new", "chair", 1, 0, last_seen_ns=t0 + 600 * 10**9, observations=12),
              node("a_new", "armchair", 2, 0, last_seen_ns=t0 + 600 * 10**9, observations=12))
    # the salience alone (existence off): mild
    plain = GroundingAgent(GroundingAgentConfig(existence=ExistenceConfig(enabled=False)))
    b = plain.resolve(ref("the chair", "chair"), g)
    assert b.top == "c_new" and b.prob("c_old") > 0.2 and b.prob("a_new") < b.prob("c_old")
    # with P(exists | n): one view where the chairs around were seen 12 times is P 0.18, still a chair
    b = agent.resolve(ref("the chair", "chair"), g)
    assert b.breakdown["c_old"].exists == pytest.approx(0.176, abs=1e-3)
    assert b.top == "c_new" and 0.1 < b.prob("c_old") < 0.2 and b.prob("a_new") < b.prob("c_old")


def test_absent_referent_and_near_misses(agent: GroundingAgent) -> None:
    g = graph(node("o1", "oven", 0, 0), node("s1", "sofa", 3, 0), node("c1", "cabinet", 5, 0))
    b = agent.resolve(ref("the fridge", "fridge"), g)
    assert b.absent and b.candidates == [] and "no fridge in the map" in b.notes[0]
    armchair = agent.resolve(ref("the armchair", "armchair"), g)
    assert armchair.absent and armchair.near_misses and armchair.near_misses[0][0] == "s1"


def test_absent_anchor_is_flagged_and_ignored(agent: GroundingAgent) -> None:
    g = graph(node("c1", "chair", 0, 0), node("c2", "chair", 3, 0), node("d1", "door", 3.5, 0))
    b = agent.resolve(ref("the chair near the piano", "chair", rels=(("near", ref("the piano", "piano")),)), g)
    check_belief(b)
    assert not b.absent and len(b.candidates) == 2 and b.margin < 1e-9
    assert b.relations[0].anchor is not None and b.relations[0].anchor.absent
    assert any("no piano in the map" in n for n in b.notes)


def test_colour_and_neighbourhood(agent: GroundingAgent) -> None:
    g = graph(node("a_violet", "armchair", 0, 0, color="violet"), node("a_green", "armchair", 2, 0, color="green"),
              node("a_red", "armchair", 4, 0, color="red"))
    b = agent.resolve(ref("the purple armchair", "armchair", ("purple",)), g)
    assert b.top == "a_violet" and b.top_prob > 0.8
    g2 = graph(node("c_brown", "chair", 0, 0, color="brown"), node("c_dark", "chair", 1, 0, color="dark brown"),
               node("c_white", "chair", 2, 0, color="white"), node("c_gray", "chair", 3, 0, color="gray"))
    b2 = agent.resolve(ref("the brown chair", "chair", ("brown",)), g2)
    assert [i for i, _ in b2.candidates[:2]] == ["c_brown", "c_dark"] and b2.top_prob > 0.7
    assert agent.resolve(ref("the grey chair", "chair", ("grey",)), g2).top == "c_gray"


def test_unknown_attribute_is_neutral(agent: GroundingAgent) -> None:
    g = graph(node("c1", "chair", 0, 0), node("c2", "chair", 1, 0))
    b = agent.resolve(ref("the fancy chair", "chair", ("fancy",)), g)
    assert len(b.candidates) == 2 and b.margin < 1e-9 and any("fancy" in n for n in b.notes)
    nocol = agent.resolve(ref("the red chair", "chair", ("red",)), g)
    assert nocol.margin < 1e-9  # nothing in the map has a colour: no evidence


def test_size_words_relative_to_the_class(agent: GroundingAgent) -> None:
    g = graph(node("big", "sofa", 0, 0, size=(1.0, 2.6, 0.9)), node("small", "sofa", 3, 0, size=(0.9, 1.4, 0.8)),
              node("bed", "bed", 6, 0, size=(2.0, 1.6, 1.0)))
    assert agent.resolve(ref("the big sofa", "sofa", ("big",)), g).top == "big"
    assert agent.resolve(ref("the small sofa", "sofa", ("small",)), g).top == "small"
    assert attribute_score(["big"], g.objects["big"], [g.objects["small"]]) > attribute_score(
        ["big"], g.objects["small"], [g.objects["big"]])


def test_l_shaped_and_two_seater_sofas(agent: GroundingAgent) -> None:
    g = graph(node("sofa_1", "sofa", 0, 0, synonyms=["couch", "3 seater sofa"]),
              node("l_1", "L shaped sofa", 3, 0, size=(1.7, 2.6, 0.85), synonyms=["sectional sofa", "sofa", "couch"]),
              node("two_1", "2 seater sofa", 6, 0, size=(0.88, 1.5, 0.85), synonyms=["loveseat", "sofa"]))
    assert agent.resolve(ref("the L shaped sofa", "sofa", ("L shaped",)), g).top == "l_1"
    assert agent.resolve(ref("the L shaped sofa", "l shaped sofa"), g).top == "l_1"
    assert agent.resolve(ref("the two seater sofa", "sofa", ("two seater",)), g).top == "two_1"
    assert agent.resolve(ref("the loveseat", "loveseat"), g).top == "two_1"
    assert agent.resolve(ref("the sectional", "sectional"), g).top == "l_1"
    assert agent.resolve(ref("the sofa", "sofa"), g).top == "sofa_1"


def test_lamp_on_the_nightstand(agent: GroundingAgent) -> None:
    g = graph(node("ns", "nightstand", 0, 0), node("lamp_on", "lamp", 0, 0, z=0.55 + 0.225),
              node("lamp_floor", "lamp", 0.6, 0.0))
    b = agent.resolve(ref("the lamp on the nightstand", "lamp", rels=(("on", ref("the nightstand", "nightstand")),)), g)
    assert b.top == "lamp_on" and b.top_prob > 0.9


def test_nested_relations(agent: GroundingAgent) -> None:
    kitchen = RoomNode("k", "kitchen", [[0, 0], [5, 0], [5, 5], [0, 5]])
    office = RoomNode("o", "office", [[6, 0], [11, 0], [11, 5], [6, 5]])
    g = graph(node("t_k", "table", 2, 2, room="k"), node("t_o", "table", 8, 2, room="o"),
              node("c_k", "chair", 2, 3.2, room="k"), node("c_o", "chair", 8, 3.2, room="o"), rooms=(kitchen, office))
    inner = ref("the table in the office", "table", rels=(("in", ref("the office", "office")),))
    b = agent.resolve(ref("the chair near the table in the office", "chair", rels=(("near", inner),)), g)
    assert b.top == "c_o" and b.relations[0].anchor is not None and b.relations[0].anchor.top == "t_o"


def test_hydra_coarse_labels(agent: GroundingAgent) -> None:
    from mapg_robot.scenegraph.hydra import from_hydra

    g = from_hydra(REPO / "tests/data/hydra/apartment_yup.json")
    for head, want in [("sofa", "seating_0"), ("armchair", "seating_0"), ("fridge", "appliance_1"),
                       ("bookshelf", "storage_4"), ("door", "door_5"), ("table", "table_2")]:
        b = agent.resolve(ref(f"the {head}", head), g)
        assert not b.absent and b.top == want, (head, b.candidates)
    assert agent.resolve(ref("the kitchen", "kitchen"), g).kind == "room"


def test_default_ground_truth_scene(agent: GroundingAgent) -> None:
    from mapg_robot.scenegraph.groundtruth import from_groundtruth

    g = from_groundtruth(REPO / "logs/default.gt.json")
    for text, head, want in [("the sofa", "sofa", "sofa_1"), ("the couch", "couch", "sofa_1"),
                             ("the refrigerator", "refrigerator", "fridge_1"), ("the bike", "bike", "bicycle_1"),
                             ("the television", "television", "tv_1"), ("the bycicle", "bycicle", "bicycle_1")]:
        assert agent.resolve(ref(text, head), g).top == want, text
    b = agent.resolve(ref("the trash can in the office", "trash can", rels=(("in", ref("the office", "office")),)), g)
    assert b.top == "trash_can_3"
    assert agent.resolve(ref("the piano", "piano"), g).absent


def test_wordnet_disabled_still_grounds_and_says_so() -> None:
    try:
        a = GroundingAgent(GroundingAgentConfig(wordnet={"enabled": False}))
        g = graph(node("s", "sofa", 0, 0), node("f", "fridge", 2, 0))
        b = a.resolve(ref("the couch", "couch"), g)
        assert b.top == "s" and any("WordNet unavailable" in n for n in b.notes)
    finally:
        GroundingAgent()  # default config: WordNet enabled again
    assert wordnet.status().error is None or wordnet.find_root() is None


def test_kernels_are_pure_and_shaped() -> None:
    a = rel.Boxes.from_nodes([node("a", "chair", 0, 0), node("b", "chair", 3, 0)])
    d = rel.Boxes.from_nodes([node("d", "door", 1, 0)])
    gap = rel.gap_3d(a, d)
    assert gap.shape == (2, 1) and gap[0, 0] < gap[1, 0]
    k = rel.near_kernel(gap)
    assert np.all((k > 0) & (k <= 1)) and k[0, 0] > k[1, 0]
    dirs, frame = rel.frame_directions("left_of", d, rel.Viewer(-3.0, 0.0, 0.0))
    assert frame == "relative" and np.allclose(dirs, [[0.0, 1.0]])
    M, frame = rel.relation_matrix("right_of", a, d, rel.Viewer(-3.0, 0.0, 0.0))
    assert M.shape == (2, 1) and frame == "relative"
    assert rel.relation_matrix("between", a, d)[0] is None


def test_modifiers_left_in_the_head_are_used(agent: GroundingAgent) -> None:
    g = graph(node("a_red", "armchair", 0, 0, color="red"), node("a_purple", "armchair", 2, 0, color="purple"),
              node("l_1", "L shaped sofa", 5, 0, size=(1.7, 2.6, 0.85)), node("s_1", "sofa", 8, 0))
    assert agent.resolve(ref("the purple armchair", "purple armchair"), g).top == "a_purple"
    assert agent.resolve(ref("the L shaped sofa", "L shaped sofa"), g).top == "l_1"
    red = agent.resolve(ref("the red one", "one"), g)
    assert red.top == "a_red"
