"""The size prior for coarse labels (grounding/size_prior.py): on a Hydra-style graph where every box is
'storage' or 'seating', the command's finer noun picks the box of its typical size."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.grounding.size_prior import size_likelihood, typical_size
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    for oid, label, xy, size in (("O0", "storage", (0.0, 0.0), (0.6, 1.2, 2.0)),     # a wardrobe, yaw unknown
                                 ("O1", "storage", (3.0, 0.0), (0.42, 0.5, 0.55)),   # a nightstand
                                 ("O2", "storage", (6.0, 0.0), (0.36, 0.95, 1.8)),   # a bookshelf, turned
                                 ("O3", "seating", (0.0, 3.0), (0.9, 2.0, 0.85)),    # a sofa
                                 ("O4", "seating", (3.0, 3.0), (0.5, 0.5, 0.9))):    # a chair
        g.add_object(ObjectNode(oid, {label: 1.0}, [xy[0], xy[1], size[2] / 2], list(size)))
    return g


@pytest.mark.parametrize("head, expect", [("wardrobe", "O0"), ("nightstand", "O1"), ("bookshelf", "O2"),
                                          ("sofa", "O3"), ("couch", "O3"), ("chair", "O4"), ("dining chair", "O4")])
def test_the_finer_noun_picks_the_box_of_its_size(head: str, expect: str) -> None:
    b = GroundingAgent().resolve(Referent(f"the {head}", head), _graph())
    assert b.top == expect and b.top_prob > 0.6, (b.candidates, b.notes)
    assert any("sizes of" in n or "box size fits" in n for n in b.notes)


def test_likelihood_known_answers() -> None:
    assert typical_size("fridge") == (1.8, 0.7, 0.7) and typical_size("kitchen fridge") == (1.8, 0.7, 0.7)
    assert typical_size("spaceship") is None and size_likelihood("spaceship", np.ones((2, 3))) is None
    lik = size_likelihood("fridge", np.array([[0.7, 0.7, 1.8], [0.7, 0.7, 3.6]]))
    assert lik[0] == pytest.approx(1.0) and lik[1] == pytest.approx(np.exp(-0.5 * (np.log(2) / 0.35) ** 2))


def test_exact_labels_get_no_size_prior() -> None:
    g = SceneGraph()
    g.add_object(ObjectNode("w1", {"wardrobe": 1.0}, [0, 0, 0.3], [0.5, 0.5, 0.6]))   # a small wardrobe
    g.add_object(ObjectNode("c1", {"cabinet": 1.0}, [3, 0, 1.0], [1.2, 0.6, 2.0]))
    b = GroundingAgent().resolve(Referent("the wardrobe", "wardrobe"), g)
    assert b.top == "w1" and not any("sizes of" in n for n in b.notes)
