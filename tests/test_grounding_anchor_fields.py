"""Anchor boxes' geometry grids kept across commands (grounding/anchor_fields.py): the values a fresh
evaluation gives, bit for bit, on shifted, grown and gathered windows; a box moved in place in the graph
(same node, same id) is evaluated again, so the density after the move is the fresh one."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.grounding.anchor_fields import FIELDS, FieldCache
from mapg_robot.grounding.box_geom import beyond_along_ray, box_surface_distance
from mapg_robot.grounding.density import SpatialAgent
from mapg_robot.grounding.frames import AnchorGeom
from tests.test_grounding_speed_retry import _first, _same, _scene


def _box(x=1.0, yaw=0.3) -> AnchorGeom:
    return AnchorGeom("box_1", "box", "object", np.array([x, 2.0, 0.5]), np.array([0.8, 0.6, 1.0]), yaw, True,
                      np.zeros((4, 2)))


def _cells(c0: int, w: int, r0: int, h: int, res: float = 0.05, origin=(-3.0, -2.0)):
    gx0, gy0 = origin[0] + c0 * res, origin[1] + r0 * res
    X = (gx0 + (np.arange(w) + 0.5) * res)[None, :].astype(np.float32)
    Y = (gy0 + (np.arange(h) + 0.5) * res)[:, None].astype(np.float32)
    return X, Y


@pytest.mark.parametrize("fn", [box_surface_distance, beyond_along_ray])
def test_kept_grids_are_the_fresh_values_on_moved_grown_and_gathered_windows(fn):
    cache, a = FieldCache(), _box()
    ev = lambda x, y: fn(x, y, a)  # noqa: E731
    for c0, w, r0, h in ((10, 80, 5, 60), (30, 80, 20, 60), (0, 40, 0, 30), (15, 50, 10, 40), (90, 30, 70, 20)):
        X, Y = _cells(c0, w, r0, h)
        got = cache.grid("f", a, X, Y, ev)
        np.testing.assert_array_equal(got, fn(X, Y, a))
        assert not got.flags.writeable  # shared between commands
    assert cache.hits == 1 and cache.misses == 4  # (15, 50, 10, 40) lies in what the first four made
    X, Y = _cells(0, 120, 0, 90)
    cols = np.r_[3:9, 50:70, 100:104]  # a retry's strips around a shared block: gathered
    np.testing.assert_array_equal(cache.grid("f", a, X[:, cols], Y[2:80], ev), fn(X[:, cols], Y[2:80], a))
    # a coarse lattice (4 x the cell, any phase) is another field: the fine one is not read for it
    Xc, Yc = _cells(1, 25, 3, 20, res=0.2)
    np.testing.assert_array_equal(cache.grid("f", a, Xc, Yc, ev), fn(Xc, Yc, a))
    # points (a goal check), float64 grids and cells that are not increasing are evaluated as they are
    pts = np.array([0.5, 1.0, 2.0], np.float32)
    np.testing.assert_array_equal(cache.grid("f", a, pts, pts, ev), fn(pts, pts, a))
    kept = len(cache._fields)
    for bad in (X[:, ::-1], np.full((1, 3), np.nan, np.float32), X.astype(np.float64)):
        np.testing.assert_array_equal(cache.grid("f", a, bad, Y[:5], ev), fn(bad, Y[:5], a))
    assert len(cache._fields) == kept


def test_another_box_or_a_turned_one_is_evaluated_again():
    cache = FieldCache()
    X, Y = _cells(10, 60, 10, 50)
    first = cache.grid("surface", _box(), X, Y, lambda x, y: box_surface_distance(x, y, _box()))
    for b in (_box(x=1.4), _box(yaw=0.9)):
        got = cache.grid("surface", b, X, Y, lambda x, y, b=b: box_surface_distance(x, y, b))
        np.testing.assert_array_equal(got, box_surface_distance(X, Y, b))
        assert not np.array_equal(got, first)


def test_the_cache_drops_the_least_recently_used_within_its_cell_budget():
    cache = FieldCache(size=3, max_total=10_000)
    X, Y = _cells(0, 50, 0, 40)  # 2,000 cells a field
    for k in range(6):
        b = _box(x=1.0 + 0.1 * k)
        cache.grid("surface", b, X, Y, lambda x, y, b=b: box_surface_distance(x, y, b))
    assert len(cache._fields) == 3 and cache.cells == 6_000
    small = FieldCache(max_total=3_000)
    for k in range(3):
        b = _box(x=1.0 + 0.1 * k)
        small.grid("surface", b, X, Y, lambda x, y, b=b: box_surface_distance(x, y, b))
    assert len(small._fields) == 1 and small.cells == 2_000
    capped = FieldCache(max_cells=1_000, max_total=2_000)  # a window larger than a field may be: not kept
    b = _box()
    got = capped.grid("surface", b, X, Y, lambda x, y: box_surface_distance(x, y, b))
    np.testing.assert_array_equal(got, box_surface_distance(X, Y, b))
    assert capped.cells == 0 and not capped._fields


def test_a_box_moved_in_place_gives_the_fresh_density_not_the_kept_grids():
    FIELDS.clear()
    g, pose = _scene(), (6.0, 8.0, 0.0)
    clauses = _first()
    agent = SpatialAgent()
    before = agent.density(clauses, g, None, pose)
    assert FIELDS.misses > 0
    hits = FIELDS.hits
    again = agent.density(clauses, g, None, pose)
    assert FIELDS.hits > hits  # the second command on the same graph reads the kept grids
    _same(again, before)
    sink = g.objects["sink_1"]  # edited in place: the same node, the same id
    sink.center[0] += 0.4
    sink.yaw += 0.5
    moved = agent.density(clauses, g, None, pose)
    FIELDS.clear()
    fresh = SpatialAgent().density(clauses, g, None, pose)
    _same(moved, fresh)
    assert not np.array_equal(moved.clause_logs[1], before.clause_logs[1][:moved.shape[0], :moved.shape[1]]) \
        or moved.shape != before.shape
