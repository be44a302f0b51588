"""Known answers for a loop closure re-registered point-to-line both ways (mapping/closure_refine.py)."""

import math

import numpy as np

from mapg_robot.config.pose_graph import PoseGraphConfig
from mapg_robot.mapping.closure_refine import two_way_refine
from mapg_robot.mapping.fit_information import refine_registration
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.mapping.pose_graph import PoseGraph2D
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_fit_information import _room, _walls

TRUTH = se2_matrix(0.4, -0.1, math.radians(8))
START = se2_matrix(0.42, -0.09, math.radians(8.5))  # ICP's answer, 2 cm and half a degree off


def _in_j(world: np.ndarray) -> np.ndarray:
    Tinv = np.linalg.inv(TRUTH)
    return world @ Tinv[:2, :2].T + Tinv[:2, 3]


def _partial_view(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """j sees the room and a surface 10 cm in front of its north wall (a shelf's edge) that i never saw."""
    rng = np.random.default_rng(seed)
    only_j = _walls([((-2.5, 1.9), (2.5, 1.9))])
    src = np.vstack([_in_j(_room()), _in_j(only_j)])
    return src + rng.normal(0, 0.01, src.shape), _room() + rng.normal(0, 0.01, _room().shape)


def _error_in_j(T: np.ndarray) -> np.ndarray:
    d = np.linalg.inv(TRUTH) @ T
    return np.array([d[0, 3], d[1, 3], math.atan2(d[1, 0], d[0, 0])])


def test_views_that_share_only_part_get_the_two_ways_mean_and_their_disagreement_as_covariance():
    src, tgt = _partial_view()
    forward = _error_in_j(refine_registration(src, tgt, START))
    assert math.hypot(*forward[:2]) > 0.008  # the surface only j saw pulls the one-way fit ~1 cm toward it
    T, extra = two_way_refine(src, tgt, START)
    e = _error_in_j(T)
    assert math.hypot(*e[:2]) < 0.6 * math.hypot(*forward[:2])
    sig = np.sqrt(np.diag(extra))
    assert sig[1] > 0.008  # across the wall: the registration says itself it can be a centimetre off
    assert abs(e[1]) < sig[1]  # ... which covers what it is off


def test_views_of_the_same_walls_agree_to_millimetres():
    rng = np.random.default_rng(4)
    src, tgt = _in_j(_room()) + rng.normal(0, 0.01, _room().shape), _room() + rng.normal(0, 0.01, _room().shape)
    T, extra = two_way_refine(src, tgt, START)
    assert math.hypot(*_error_in_j(T)[:2]) < 0.002
    assert np.all(np.sqrt(np.diag(extra)) < [0.003, 0.003, 0.001])  # beam noise (1 cm) only


def test_neither_way_converging_keeps_the_callers_answer():
    room = _room()
    assert two_way_refine(room + [0, 50], room, np.eye(4)) is None


def _lift(xy: np.ndarray) -> np.ndarray:
    return np.vstack([np.column_stack([xy, np.full(len(xy), z)]) for z in (0.3, 1.0, 1.7)])


def _closer(refine: bool) -> LoopCloser:
    """A LoopCloser as PoseGraph2D sets it up (refine), or one on its own (no refinement)."""
    cfg = PoseGraphConfig()
    closer = LoopCloser(cfg.loop_closure)
    if refine:
        PoseGraph2D(cfg, closer)
    return closer


def test_the_pose_graph_refines_closures_for_every_front_end():
    src, tgt = _partial_view(seed=5)
    got = {}
    for refine in (False, True):
        closer = _closer(refine)
        assert closer.refine_max_corr_m == (PoseGraphConfig().noise.fit_max_corr_m if refine else None)
        lc = closer.verify_from(_lift(src), _lift(tgt), START, START, 1.0, (0, 1), "icp")
        assert lc.accepted and closer.refined == int(refine)
        got[refine] = lc
    plain, refined = got[False], got[True]
    assert math.hypot(*_error_in_j(refined.T_i_j)[:2]) < math.hypot(*_error_in_j(plain.T_i_j)[:2])
    assert np.sqrt(refined.cov[1, 1]) > 0.008 > np.sqrt(plain.cov[1, 1])  # the disagreement is in its covariance


def test_a_revisit_that_shares_mostly_the_other_face_of_a_wall_is_rejected_when_refined():
    from tests.test_fit_faces import FACE_I, FACE_J, TRUTH as ACROSS

    rng = np.random.default_rng(6)
    shared = _walls([((3.3, -4.5), (3.7, 1.5))])  # one wall both sides see; the rest is the wall's two faces
    Tinv = np.linalg.inv(ACROSS)
    src = np.vstack([shared, FACE_J]) @ Tinv[:2, :2].T + Tinv[:2, 3]
    tgt = np.vstack([shared, FACE_I])
    src, tgt = src + rng.normal(0, 0.005, src.shape), tgt + rng.normal(0, 0.005, tgt.shape)
    got = {}
    for refine in (False, True):
        closer = _closer(refine)
        got[refine] = closer.verify_from(_lift(src), _lift(tgt), ACROSS, ACROSS, 1.0, (0, 1), "icp")
        assert closer.facing_rejected == int(refine)
    assert got[False].accepted and got[False].fitness > 0.9  # ICP counts both faces as inliers
    assert not got[True].accepted and "facing fitness" in got[True].reason


def test_a_way_that_icp_left_out_of_reach_starts_again_from_the_other_ways_answer():
    # j 3.3 m from i, ICP's answer 0.034 rad off and 11 cm off in i's frame but exact in j's: the forward
    # fit (translation in i's frame) must run more than its 0.1 m, the reverse (in j's frame) need not
    truth = se2_matrix(2.8, -1.8, math.radians(8))
    Tji = np.linalg.inv(truth)
    start = np.linalg.inv(se2_matrix(Tji[0, 3], Tji[1, 3], math.atan2(Tji[1, 0], Tji[0, 0]) - 0.034))
    rng = np.random.default_rng(7)
    Tinv = np.linalg.inv(truth)
    only_j = _walls([((-2.5, 1.9), (2.5, 1.9))])  # a shelf's edge only j sees: the two ways disagree
    src = np.vstack([_room(), only_j]) @ Tinv[:2, :2].T + Tinv[:2, 3]
    src, tgt = src + rng.normal(0, 0.01, src.shape), _room() + rng.normal(0, 0.01, _room().shape)
    assert np.linalg.norm(start[:2, 3] - truth[:2, 3]) > 0.1
    assert np.linalg.norm(np.linalg.inv(start)[:2, 3] - Tinv[:2, 3]) < 0.01
    assert refine_registration(src, tgt, start) is None  # out of the forward fit's reach
    T, extra = two_way_refine(src, tgt, start)
    d = np.linalg.inv(truth) @ T
    assert math.hypot(d[0, 3], d[1, 3]) < 0.01
    assert np.sqrt(extra[1, 1]) > 0.003  # both ways ran: their disagreement is in the covariance
