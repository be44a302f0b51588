"""Coarse kernel grids kept between attempts: a hit is the grid the spec would compute, any change
of what the kernel reads is a miss, and a density is the same warm or cold."""

from __future__ import annotations

import dataclasses

import numpy as np

from mapg_robot.grounding import grid_cache
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent, _summed
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    for k, (x, y) in enumerate(((0.0, 0.0), (9.0, 0.5), (-8.0, 7.0))):
        g.add_object(ObjectNode(f"sofa_{k}", {"sofa": 1.0}, [x, y, 0.4], [0.9, 2.0, 0.8], yaw=0.4 * k, has_front=True))
    for k, (x, y) in enumerate(((2.5, 1.0), (-6.0, -6.0), (7.0, 6.0))):
        g.add_object(ObjectNode(f"lamp_{k}", {"lamp": 1.0}, [x, y, 0.2], [0.25, 0.25, 0.45]))
    return g


def _clauses(frame: str = "intrinsic"):
    sofa, lamp = Referent("the sofa", "sofa"), Referent("the lamp", "lamp")
    return [ResolvedClause(Clause("left_of", sofa, distance_m=1.5, frame=frame), {"sofa_0": 0.5, "sofa_1": 0.3, "sofa_2": 0.2}),
            ResolvedClause(Clause("at_distance", lamp, distance_m=2.0), {"lamp_0": 0.5, "lamp_1": 0.3, "lamp_2": 0.2})]


def test_hit_is_the_computed_grid_and_changes_miss():
    grid_cache.clear()
    g, agent = _graph(), SpatialAgent()
    specs, _ = agent.specs_for(_clauses()[0], g, np.array([0.0, -3.0]))
    X = (np.arange(40) * 0.2 - 4.0)[None, :].astype(np.float32)
    Y = (np.arange(30) * 0.2 - 3.0)[:, None].astype(np.float32)
    calls = []

    def compute(s):
        calls.append(1)
        return _summed(s.evaluate(X, Y, 0.2), (30, 40))

    a = grid_cache.grid(specs[0], X, Y, 0.2, lambda: compute(specs[0]))
    a[:] = 0.0  # the caller's copy
    b = grid_cache.grid(specs[0], X, Y, 0.2, lambda: compute(specs[0]))
    assert len(calls) == 1
    np.testing.assert_array_equal(b, _summed(specs[0].evaluate(X, Y, 0.2), (30, 40)))
    other = dataclasses.replace(specs[0], params={**specs[0].params, "d0": 2.5})
    grid_cache.grid(other, X, Y, 0.2, lambda: compute(other))
    grid_cache.grid(specs[0], X + np.float32(0.05), Y, 0.2, lambda: compute(specs[0]))
    moved = dataclasses.replace(specs[0], anchor=dataclasses.replace(specs[0].anchor, yaw=specs[0].anchor.yaw + 0.1))
    grid_cache.grid(moved, X, Y, 0.2, lambda: compute(moved))
    assert len(calls) == 4


def test_density_is_the_same_warm_or_cold():
    g = _graph()
    kw = dict(robot_pose=(0.0, -3.0, 0.0), bounds=None)
    grid_cache.clear()
    cold = SpatialAgent().density(_clauses(), g, None, **kw)
    warm = SpatialAgent().density(_clauses("relative"), g, None, **kw)  # the retry: clause 0 changes
    warm = SpatialAgent().density(_clauses(), g, None, **kw)
    np.testing.assert_array_equal(cold.log_density, warm.log_density)
    np.testing.assert_array_equal(cold.z, warm.z)
    assert cold.origin == warm.origin and cold.shape == warm.shape
