"""The Grounding Agent's per-graph arrays are kept between commands and rebuilt whenever the
graph's objects change (added, removed, replaced, reordered, edited in place)."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding import wordnet
from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.referent_context import ContextCache, GraphArrays
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    g.add_object(ObjectNode("chair_0", {"chair": 1.0}, [1.0, 0.0, 0.45], [0.5, 0.45, 0.9]))
    g.add_object(ObjectNode("chair_1", {"chair": 1.0}, [5.0, 0.0, 0.45], [0.5, 0.45, 0.9]))
    g.add_object(ObjectNode("fridge_0", {"fridge": 1.0}, [3.0, 2.0, 0.9], [0.7, 0.7, 1.85], has_front=True))
    return g


def _top(agent: GroundingAgent, g: SceneGraph, head: str, pose=(0.0, 0.0, 0.0)) -> str:
    return agent.resolve(Referent(f"the {head}", head), g, pose).top


@pytest.fixture()
def agent() -> GroundingAgent:
    return GroundingAgent()


def test_unchanged_graph_reuses_the_arrays(agent):
    g = _graph()
    _top(agent, g, "chair")
    a1 = agent.contexts.arrays(g)
    _top(agent, g, "fridge", (4.0, 0.0, 0.0))
    assert agent.contexts.arrays(g) is a1
    assert agent.contexts.misses == 1 and agent.contexts.hits >= 2


@pytest.mark.parametrize("edit", ["move", "relabel_in_place", "add", "remove", "replace", "reorder", "attribute",
                                  "votes", "resize", "front"])
def test_any_change_rebuilds(agent, edit):
    g = _graph()
    before = agent.contexts.arrays(g)
    o = g.objects["chair_0"]
    if edit == "move":
        o.center[0] = 9.0  # an in-place edit of the array
    elif edit == "relabel_in_place":
        o.labels.clear()
        o.labels["stool"] = 1.0
    elif edit == "add":
        g.add_object(ObjectNode("lamp_0", {"lamp": 1.0}, [0.0, 3.0, 0.2], [0.25, 0.25, 0.45]))
    elif edit == "remove":
        g.remove_object("chair_1")
    elif edit == "replace":
        g.add_object(o.copy(), replace=True)
    elif edit == "reorder":
        g.objects = {k: g.objects[k] for k in reversed(list(g.objects))}
    elif edit == "attribute":
        o.attributes["color"] = "red"
    elif edit == "votes":
        o.labels["armchair"] = 0.4
        o.observations = 12
    elif edit == "resize":
        o.size = np.array([2.0, 2.0, 0.9])
    elif edit == "front":
        o.has_front = True
    after = agent.contexts.arrays(g)
    assert after is not before
    assert [n.id for n in after.nodes] == list(g.objects)
    fresh = GraphArrays(g, agent.config)
    np.testing.assert_array_equal(after.boxes.center, fresh.boxes.center)
    np.testing.assert_array_equal(after.boxes.size, fresh.boxes.size)
    np.testing.assert_array_equal(after.boxes.has_front, fresh.boxes.has_front)
    assert after.posteriors == fresh.posteriors


def test_beliefs_follow_the_edited_graph(agent):
    g = _graph()
    assert _top(agent, g, "chair") == "chair_0"  # the nearer chair
    g.objects["chair_0"].center[:2] = (8.0, 0.0)  # moved in place, now the farther one
    assert _top(agent, g, "chair") == "chair_1"
    g.objects["chair_1"].labels.clear()
    g.objects["chair_1"].labels["sofa"] = 1.0  # relabelled in place
    assert _top(agent, g, "chair") == "chair_0"
    assert _top(agent, g, "sofa") == "chair_1"


def test_cached_arrays_are_read_only(agent):
    g = _graph()
    arr = agent.contexts.arrays(g)
    scores, _ = arr.label_scores("chair")
    with pytest.raises(ValueError):
        scores[0] = 0.0
    with pytest.raises(ValueError):
        arr.boxes.center[0, 0] = 1.0


def test_bounded_and_cleared_with_wordnet(agent):
    cache = ContextCache(agent.config, size=2)
    graphs = [_graph() for _ in range(3)]
    for g in graphs:
        cache.arrays(g)
    assert len(cache._entries) == 2
    cache.arrays(graphs[0])  # evicted: rebuilt
    assert cache.misses == 4
    wordnet.reset()  # label similarities depend on WordNet
    assert not cache._entries
