"""The refinement's one-round evaluation of every clause (point_plan.py) gives the very values of the
clause-by-clause evaluator, with equal and unequal numbers of kept candidates (padding), lone
candidates and both distance conventions; kinds without a stacked form fall back."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.grounding.box_geom import maximum_const
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.point_eval import PointEvaluator
from mapg_robot.grounding.point_plan import plan
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _graph() -> SceneGraph:
    g = SceneGraph()
    for k, (x, y) in enumerate(((0.0, 0.0), (4.0, 0.5), (-3.0, 3.0))):
        g.add_object(ObjectNode(f"sofa_{k}", {"sofa": 1.0}, [x, y, 0.4], [1.8, 0.9, 0.8], yaw=0.4 * k, has_front=True))
    for k, (x, y) in enumerate(((1.5, 1.5), (-2.0, -2.5), (3.0, -2.0))):
        g.add_object(ObjectNode(f"lamp_{k}", {"lamp": 1.0}, [x, y, 0.3], [0.3, 0.3, 0.6]))
    for k, (x, y) in enumerate(((-1.0, 2.0), (2.5, 3.0))):
        g.add_object(ObjectNode(f"fridge_{k}", {"fridge": 1.0}, [x, y, 0.9], [0.7, 0.7, 1.8], yaw=-0.7 * k))
    return g


def _clauses():
    sofa, lamp, fridge = Referent("the sofa", "sofa"), Referent("the lamp", "lamp"), Referent("the fridge", "fridge")
    return [ResolvedClause(Clause("left_of", sofa, distance_m=1.5, frame="intrinsic"),
                           {"sofa_0": 0.5, "sofa_1": 0.3, "sofa_2": 0.2}),
            ResolvedClause(Clause("at_distance", lamp, distance_m=2.0), {"lamp_0": 0.5, "lamp_1": 0.3, "lamp_2": 0.2}),
            ResolvedClause(Clause("at_distance", fridge, distance_m=1.0), {"fridge_0": 0.7, "fridge_1": 0.3})]


@pytest.mark.parametrize("mode", ["surface", "center"])
@pytest.mark.parametrize("keep", [None, [[0, 1, 2], [0, 1, 2], [0, 1]], [[2], [0, 2], [1]], [[0], [1], [0]],
                                  [[1, 2], [0], [0, 1]]])
def test_one_round_equals_clause_by_clause(mode, keep):
    d = SpatialAgent(SpatialConfig(distance_from=mode)).density(_clauses(), _graph(), None, (0.0, -4.0, 0.0),
                                                                 bounds=(-6, 6, -6, 6))
    ev = d.evaluate
    assert isinstance(ev, PointEvaluator)
    rng = np.random.default_rng(7)
    pts = np.vstack([rng.uniform(-5, 5, (40, 2)), [[0.0, 0.0], [1.5, 1.5]]])  # anchors' centers too
    ks = [list(range(len(ss))) for ss in ev.specs] if keep is None else keep
    pl = plan(ev.specs, ev.norms, ks)
    assert pl is not None
    fast = pl(pts[:, 0], pts[:, 1]) - ev.l_all
    ev._plans[None if keep is None else tuple(tuple(k) for k in keep)] = None  # the clause-by-clause path
    slow = ev(pts, keep)
    np.testing.assert_array_equal(fast, slow)
    assert np.isfinite(slow).all()


def test_the_evaluator_uses_the_plan_and_falls_back_without_one():
    g = _graph()
    d = SpatialAgent().density(_clauses(), g, None, (0.0, -4.0, 0.0), bounds=(-6, 6, -6, 6))
    pts = np.random.default_rng(1).uniform(-4, 4, (9, 2))
    first = d.evaluate(pts)
    assert d.evaluate._plans[None] is not None
    np.testing.assert_array_equal(d.evaluate(pts), first)
    near = [ResolvedClause(Clause("near", Referent("the lamp", "lamp")), {"lamp_0": 0.5, "lamp_1": 0.5})]
    dn = SpatialAgent().density(_clauses()[:1] + near, g, None, (0.0, -4.0, 0.0), bounds=(-6, 6, -6, 6))
    assert np.isfinite(dn.evaluate(pts)).all()
    assert dn.evaluate._plans[None] is None  # "near" has no stacked form: clause by clause


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_maximum_against_a_constant_array_is_the_scalar_maximum(dtype):
    rng = np.random.default_rng(2)
    a = rng.normal(size=(80, 90)).astype(dtype)
    a[0, :3] = [np.inf, -np.inf, np.nan]
    a[1, :2] = [0.0, -0.0]
    for v in (0.0, 1e-9, 0.3):
        want = np.maximum(a, v)
        np.testing.assert_array_equal(maximum_const(a, v), want)
        b = a.copy()
        assert maximum_const(b, v, out=b) is b
        np.testing.assert_array_equal(b, want)
        assert maximum_const(a, v).dtype == want.dtype


def test_the_stencil_fit_without_linalg_wrappers_is_numpys_det_and_solve():
    """goals._quad_offset calls np.linalg.det / solve's LAPACK gufuncs directly: the same values."""
    from mapg_robot.grounding import goals

    rng = np.random.default_rng(12)
    fits = 0
    for _ in range(20000):
        vals = -np.abs(rng.standard_normal(9)) * 10.0 ** rng.uniform(-4, 3, 9) + rng.standard_normal(9)
        a = goals._PINV @ vals
        H = np.array([[2 * a[3], a[5]], [a[5], 2 * a[4]]])
        assert goals._det(H) == np.linalg.det(H)
        got = goals._quad_offset(vals)
        if np.linalg.det(H) <= 0 or H[0, 0] >= 0:
            assert got is None
        else:
            fits += 1
            np.testing.assert_array_equal(got, -np.linalg.solve(H, a[1:3]))
    assert fits > 1000
