"""A corrective retry in the other frame takes its first attempt's metric grids of the directional
clause (component_memo.py: the distance beyond the box does not depend on the frame) and gives bit
for bit the density computed from scratch; a changed distance or box is evaluated again."""

from __future__ import annotations

import dataclasses

import numpy as np

from mapg_robot.grounding.component_memo import ComponentMemo
from mapg_robot.grounding.density import SpatialAgent
from tests.test_grounding_speed_retry import _first, _same, _scene


def _other_frame(first, frame="relative", **clause):
    c = dataclasses.replace(first[0].clause, frame=frame, **clause)
    return [dataclasses.replace(first[0], clause=c), *first[1:]]


def test_the_other_frame_takes_the_metric_grids_and_is_the_fresh_density():
    g, agent, pose = _scene(), SpatialAgent(), (6.0, 8.0, 0.0)
    first = _first()
    d1 = agent.density(first, g, None, pose)
    # the three chairs' metric grids on the coarse window, the two kept on the focused one (chair_3 culled)
    assert [s.anchor.id for s in d1.evaluate.specs[0]] == ["chair_1", "chair_2"]
    assert len(d1.memo.grids) == 5 and d1.memo.taken == 0
    retry = _other_frame(first)
    reused = agent.density(retry, g, None, pose, reuse=d1)
    assert reused.memo.taken == 5  # the coarse ones as they are, the fine ones on a moved window
    assert (reused.origin, reused.shape) != (d1.origin, d1.shape)
    fresh = SpatialAgent().density(retry, g, None, pose)
    assert fresh.memo.taken == 0
    _same(reused, fresh)
    assert all(not grid.flags.writeable for _, _, grid in reused.memo.grids.values())  # shared: read-only


def test_a_changed_distance_or_box_is_evaluated_again():
    g, agent, pose = _scene(), SpatialAgent(), (6.0, 8.0, 0.0)
    first = _first()
    d1 = agent.density(first, g, None, pose)
    farther = _other_frame(first, distance_m=1.7)
    got = agent.density(farther, g, None, pose, reuse=d1)
    assert got.memo.taken == 0
    _same(got, SpatialAgent().density(farther, g, None, pose))
    moved = _scene()
    chair = moved.objects["chair_2"]
    chair.center = chair.center + np.array([0.3, 0.0, 0.0])
    retry = _other_frame(first)
    got = SpatialAgent().density(retry, moved, None, pose, reuse=d1)
    assert got.memo.taken == 3  # chair_1 and chair_3 coarse, chair_1 fine; the moved chair_2 made again
    _same(got, SpatialAgent().density(retry, moved, None, pose))


def test_no_first_attempt_no_grids_taken():
    memo = ComponentMemo()
    d = SpatialAgent().density(_first(), _scene(), None, (6.0, 8.0, 0.0))
    spec = next(s for ss in d.evaluate.specs for s in ss if s.metric_key() is not None)
    X = np.zeros((1, 4), np.float32)
    Y = np.zeros((3, 1), np.float32)
    assert memo.metric(spec, X, Y, 0.05) is None


def test_the_cells_outside_a_shared_span_are_np_r_s():
    from mapg_robot.grounding.fine_reuse import _outside

    for n, a, b in [(10, 2, 7), (5, 0, 5), (8, 0, 3), (8, 3, 8), (260, 4, 256), (0, 0, 0), (6, 6, 6)]:
        got, want = _outside(n, a, b), np.r_[0:a, b:n]
        assert got.dtype == want.dtype and np.array_equal(got, want)
