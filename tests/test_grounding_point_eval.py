"""The density's point evaluator near a point (the candidates that matter there) gives the very
values of the full one, so goal refinement is unchanged; far candidates are left out."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding import goals as G
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    for k, (x, y) in enumerate(((0.0, 0.0), (9.0, 0.5), (-8.0, 7.0))):
        g.add_object(ObjectNode(f"chair_{k}", {"chair": 1.0}, [x, y, 0.45], [0.5, 0.45, 0.9], yaw=0.3 * k, has_front=True))
    for k, (x, y) in enumerate(((2.5, 1.0), (-6.0, -6.0))):
        g.add_object(ObjectNode(f"lamp_{k}", {"lamp": 1.0}, [x, y, 0.2], [0.25, 0.25, 0.45]))
    return g


def _density_clauses():
    chair, lamp = Referent("the chair", "chair"), Referent("the lamp", "lamp")
    return [ResolvedClause(Clause("left_of", chair, distance_m=1.5, frame="intrinsic"),
                           {"chair_0": 0.5, "chair_1": 0.3, "chair_2": 0.2}),
            ResolvedClause(Clause("at_distance", lamp, distance_m=2.0), {"lamp_0": 0.6, "lamp_1": 0.4})]


def _density(g):
    return SpatialAgent().density(_density_clauses(), g, None, (0.0, -3.0, 0.0), bounds=(-12, 12, -10, 10))


def test_near_evaluator_equals_the_full_one():
    d = _density(_graph())
    r, c = np.unravel_index(int(np.argmax(d.log_density)), d.shape)
    xy = np.array(d.cell_center(int(r), int(c)))
    near = d.evaluate.near(xy)
    assert near is not d.evaluate  # the far chairs and lamp were left out around the peak
    rng = np.random.default_rng(0)
    pts = xy + rng.uniform(-3 * d.resolution, 3 * d.resolution, (200, 2))
    np.testing.assert_array_equal(near(pts), d.evaluate(pts))
    far = np.array([[9.0, 2.5], [-8.0, 8.5]])  # outside the block: every candidate
    np.testing.assert_array_equal(near(far), d.evaluate(far))


def test_refined_peak_is_the_full_evaluators():
    d = _density(_graph())
    fast = G.peak(d)
    d.evaluate = d.evaluate.__call__  # a plain function: no `near`
    slow = G.peak(d)
    np.testing.assert_array_equal(fast.xyz, slow.xyz)


@pytest.mark.parametrize("mode", ["surface", "center"])
def test_stacked_rows_are_each_candidates_own_sum(mode):
    from mapg_robot.config.spatial import SpatialConfig
    from mapg_robot.grounding.point_kernels import stacked

    g = _graph()
    agent = SpatialAgent(SpatialConfig(distance_from=mode))
    rng = np.random.default_rng(3)
    for rc in (_density_clauses()):
        specs, _ = agent.specs_for(rc, g, np.array([0.0, -3.0]))
        pts = rng.uniform(-9, 9, (9, 2))
        rows = stacked(specs, pts[:, 0], pts[:, 1])
        assert rows is not None and rows.shape == (len(specs), 9)
        for k, s in enumerate(specs):
            acc = 0
            for v in s.evaluate(pts[:, 0], pts[:, 1]).values():
                acc = acc + v
            np.testing.assert_array_equal(rows[k], acc)
            np.testing.assert_array_equal(stacked([s], pts[:, 0], pts[:, 1])[0], acc)  # one candidate alone too


def test_stacked_declines_what_it_has_no_form_for():
    from mapg_robot.grounding.point_kernels import stacked

    g = _graph()
    rc = ResolvedClause(Clause("near", Referent("the chair", "chair")), {"chair_0": 0.5, "chair_1": 0.5})
    specs, _ = SpatialAgent().specs_for(rc, g, None)
    assert stacked(specs, np.zeros(3), np.zeros(3)) is None
