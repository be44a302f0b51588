"""A corrective retry that takes its first attempt's fine grids for the unchanged clauses
(fine_reuse.py) gives bit for bit the density computed from scratch; the component grids a plot
asks for are those of an eager evaluation; the cached anchor geometry follows an edited node."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mapg_robot.grounding import density as D
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.goals import peak
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph


def _scene() -> SceneGraph:
    g = SceneGraph()
    for i, (x, y) in enumerate(((2.0, 2.0), (14.0, 3.0), (8.0, 14.0)), 1):
        g.add_object(ObjectNode(f"chair_{i}", {"chair": 1.0}, [x, y, 0.45], [0.5, 0.5, 0.9], 0.3 * i, True))
    for i, (x, y) in enumerate(((3.0, 4.5), (12.0, 5.0), (9.0, 11.0)), 1):
        g.add_object(ObjectNode(f"sink_{i}", {"sink": 1.0}, [x, y, 0.45], [0.6, 0.6, 0.9], -0.2 * i, False))
    for i, (x, y) in enumerate(((4.0, 1.0), (13.0, 7.0)), 1):
        g.add_object(ObjectNode(f"lamp_{i}", {"lamp": 1.0}, [x, y, 0.3], [0.3, 0.3, 0.6]))
    return g


def _first(lamp_clause: bool = True):
    out = [ResolvedClause(Clause("in_front_of", Referent("the chair", "chair"), distance_m=1.5),
                          {"chair_1": 0.5, "chair_2": 0.3, "chair_3": 0.2}),
           ResolvedClause(Clause("at_distance", Referent("the sink", "sink"), distance_m=1.2),
                          {"sink_1": 0.5, "sink_2": 0.3, "sink_3": 0.2})]
    if lamp_clause:
        out.append(ResolvedClause(Clause("at_distance", Referent("the lamp", "lamp"), distance_m=2.0),
                                  {"lamp_1": 0.6, "lamp_2": 0.4}))
    return out


def _same(a, b):
    for x, y in [(a.log_density, b.log_density), (a.log_likelihood, b.log_likelihood), (a.z, b.z),
                 *zip(a.clause_logs, b.clause_logs)]:
        np.testing.assert_array_equal(x, y)
    assert a.origin == b.origin and a.shape == b.shape
    assert a.summary()["clauses"] == b.summary()["clauses"]
    for ca, cb in zip(a.evaluate.cand_grids, b.evaluate.cand_grids):
        for x, y in zip(ca, cb):
            np.testing.assert_array_equal(x, y)
    assert a.evaluate.norms == b.evaluate.norms
    np.testing.assert_array_equal(peak(a).xyz, peak(b).xyz)


@pytest.mark.parametrize("lamp_clause", [True, False])
def test_a_retry_taking_the_first_attempts_fine_grids_is_the_fresh_density(monkeypatch, lamp_clause):
    g, agent, pose = _scene(), SpatialAgent(), (6.0, 8.0, 0.0)
    first = _first(lamp_clause)
    d1 = agent.density(first, g, None, pose)
    assert d1.fine is not None  # a focused window: its grids are kept for a retry
    retry = [dataclasses.replace(first[0], clause=dataclasses.replace(first[0].clause, frame="relative")),
             *first[1:]]
    taken = []
    orig = D.reuse_clause
    monkeypatch.setattr(D, "reuse_clause", lambda *a, **k: (taken.append(r := orig(*a, **k)), r)[1])
    reused = agent.density(retry, g, None, pose, reuse=d1)
    monkeypatch.setattr(D, "reuse_clause", orig)
    assert taken[0] is None and all(t is not None for t in taken[1:])  # clause 0 changed; the others taken
    assert (reused.origin, reused.shape) != (d1.origin, d1.shape)  # a moved window: shared cells and the rest
    fresh = SpatialAgent().density(retry, g, None, pose)
    _same(reused, fresh)


def test_a_changed_offset_or_kernel_is_not_taken(monkeypatch):
    g, agent, pose = _scene(), SpatialAgent(), (6.0, 8.0, 0.0)
    first = _first()
    d1 = agent.density(first, g, None, pose)
    other = [first[0], dataclasses.replace(first[1], clause=dataclasses.replace(first[1].clause, distance_m=1.3)),
             dataclasses.replace(first[2], anchor={"lamp_1": 0.5, "lamp_2": 0.5})]
    taken = []
    orig = D.reuse_clause
    monkeypatch.setattr(D, "reuse_clause", lambda *a, **k: (taken.append(r := orig(*a, **k)), r)[1])
    again = agent.density(other, g, None, pose, reuse=d1)
    monkeypatch.setattr(D, "reuse_clause", orig)
    assert taken[1] is None and taken[2] is None  # another distance, other weights: evaluated
    _same(again, SpatialAgent().density(other, g, None, pose))


@pytest.mark.parametrize("shift", [(-8, -8), (4, -12), (0, 6), (10, 3)])
def test_shared_cells_and_the_rest_equal_a_whole_evaluation(shift, monkeypatch):
    """Clause grids on a window moved by (rows, cols) from the recorded one, with fixed offsets."""
    from mapg_robot.grounding.fine_reuse import FineRecord

    g, agent = _scene(), SpatialAgent()
    rcs = _first()
    specs = [agent.specs_for(rc, g, np.array([6.0, 8.0]))[0] for rc in rcs]
    offsets = [[-1.5 - 0.25 * k for k in range(len(ss))] if len(ss) > 1 else [0.0] for ss in specs]
    keys = [[s.content_key() for s in ss] for ss in specs]
    res, (h, w) = 0.05, (120, 140)

    def grid(r0, c0, hh, ww):
        x = 1.0 + (c0 + np.arange(ww) + 0.5) * res
        y = 2.0 + (r0 + np.arange(hh) + 0.5) * res
        return x[None, :].astype(np.float32), y[:, None].astype(np.float32)

    X1, Y1 = grid(0, 0, h, w)
    logs1, cands1, norms1, mixes1, _ = agent._clause_logs(specs, X1, Y1, res, (h, w), False, offsets)
    old = FineRecord(X1, Y1, res, [(keys[i], offsets[i], cands1[i], logs1[i], mixes1[i]) for i in range(len(specs))])
    X2, Y2 = grid(shift[0], shift[1], h + 4, w - 4)
    taken = []
    orig = D.reuse_clause
    monkeypatch.setattr(D, "reuse_clause", lambda *a, **k: (taken.append(r := orig(*a, **k)), r)[1])
    got = agent._clause_logs(specs, X2, Y2, res, (h + 4, w - 4), False, offsets, old, keys)
    monkeypatch.setattr(D, "reuse_clause", orig)
    assert len(taken) == len(specs) and all(t is not None for t in taken)
    fresh = agent._clause_logs(specs, X2, Y2, res, (h + 4, w - 4), False, offsets)
    for ci in range(len(specs)):
        np.testing.assert_array_equal(got[0][ci], fresh[0][ci])
        for a, b in zip(got[1][ci], fresh[1][ci]):
            np.testing.assert_array_equal(a, b)
        assert got[2][ci] == fresh[2][ci]
        for a, b in zip(got[3][ci], fresh[3][ci]):
            if isinstance(a, list):
                for x, y in zip(a, b):
                    np.testing.assert_array_equal(x, y)
            elif a is None:
                assert b is None
            else:
                np.testing.assert_array_equal(a, b)


def test_the_plot_components_are_the_kernels_mixed_over_the_belief():
    """`components` (made when a plot asks): the at-distance clause's metric component is
    log sum_o B(o) exp(-(s_o - d0)^2 / (2 sigma^2)), s_o the distance to sink o's box."""
    g = _scene()
    d = SpatialAgent().density(_first(), g, None, (6.0, 8.0, 0.0))
    comps = d.components
    assert set(comps[0]) == {"metric", "spatial"} and set(comps[1]) == {"metric"}
    ss = d._components[1][0]
    X, Y = d.xs[None, :], d.ys[:, None]
    terms = []
    for s in ss:
        a = s.anchor
        c, sn = np.cos(a.yaw), np.sin(a.yaw)
        lx, ly = c * (X - a.center[0]) + sn * (Y - a.center[1]), -sn * (X - a.center[0]) + c * (Y - a.center[1])
        dist = np.hypot(np.maximum(np.abs(lx) - a.size[0] / 2, 0), np.maximum(np.abs(ly) - a.size[1] / 2, 0))
        terms.append(np.log(s.weight) - (dist - s.params["d0"]) ** 2 / (2 * s.params["sigma_m"] ** 2))
    np.testing.assert_allclose(comps[1]["metric"], np.logaddexp.reduce(terms), atol=2e-3)


def test_the_anchor_geometry_follows_an_edited_node():
    g = _scene()
    agent = SpatialAgent()
    a1 = agent.anchor_geom(g, "chair_1")
    assert agent.anchor_geom(g, "chair_1") is a1  # kept
    with pytest.raises(ValueError):
        a1.center[0] = 0.0  # shared between densities: read-only
    g.objects["chair_1"].center[0] += 0.5  # moved in place
    a2 = agent.anchor_geom(g, "chair_1")
    assert a2 is not a1 and a2.center[0] == pytest.approx(2.5)
    g.objects["chair_1"].labels = {"armchair": 1.0}
    assert agent.anchor_geom(g, "chair_1").label == "armchair"


@pytest.mark.parametrize("hole", [None, (0, 0), (2, -2), (3, 3), (-3, 1), (4, 0), (6, 6)])
def test_a_seen_neighbourhood_answers_for_the_refined_likelihood_peak(hole):
    """answers._seen_around_likelihood_peak says True only when the refined likelihood peak is in a
    known cell (so `_described` may skip refining it), and False when an unknown cell is that close."""
    from mapg_robot.grounding import goals as G
    from mapg_robot.grounding.answers import _seen_around_likelihood_peak
    from mapg_robot.grounding.freespace import FreeSpace
    from mapg_robot.grounding.reach import is_unknown

    g = _scene()
    known = np.ones((400, 400), bool)
    fs = FreeSpace.from_masks((-2.0, -2.0), 0.05, np.zeros((400, 400), bool), known)
    d = SpatialAgent().density(_first(), g, fs, (6.0, 8.0, 0.0))
    r, c = divmod(int(np.argmax(d.log_likelihood)), d.shape[1])
    x, y = d.cell_center(r, c)
    if hole is not None:
        fr, fc = fs.cell_of(x + hole[1] * d.resolution, y + hole[0] * d.resolution)
        fs.known[fr, fc] = False
    seen = _seen_around_likelihood_peak(d, fs)
    peak = G.likelihood_peak(d)
    if seen:
        assert not is_unknown(fs, *peak.xyz[:2])
    # the peak may lie 2.5 cells from the arg-max cell's center: cells up to 3 away are checked
    assert seen is (hole is None or max(abs(hole[0]), abs(hole[1])) >= 4)
