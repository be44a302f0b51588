"""Known answers for the registration covariance from the fit (mapping/fit_information.py)."""

import math

import numpy as np

from mapg_robot.mapping.fit_information import refine_registration, registration_information
from mapg_robot.msgs.geometry import se2_matrix


def _walls(segments, step=0.02):
    pts = []
    for (x0, y0), (x1, y1) in segments:
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / step))
        pts.append(np.column_stack([np.linspace(x0, x1, n), np.linspace(y0, y1, n)]))
    return np.vstack(pts)


def _pair(world, T_i_j, rng, noise=0.005):
    """Target = the world in frame i (identity), source = the same world in frame j."""
    Tinv = np.linalg.inv(T_i_j)
    src = world @ Tinv[:2, :2].T + Tinv[:2, 3]
    return src + rng.normal(0, noise, src.shape), world + rng.normal(0, noise, world.shape)


def test_a_corridor_leaves_the_position_along_it_unconstrained():
    rng = np.random.default_rng(0)
    corridor = _walls([((-10, 1), (10, 1)), ((-10, -1), (10, -1))])
    T = se2_matrix(0.3, 0.0, 0.0)
    src, tgt = _pair(corridor, T, rng)
    info = registration_information(src, tgt, T)
    sx, sy, syaw = info.sigmas
    assert sx > 20 * sy  # along the corridor: only what beam noise tilting the normals gives (3 cm here)
    assert sy < 0.01 and syaw < 0.005  # across it and its yaw: the walls
    assert 0.003 < info.rms_m < 0.02 and info.overlap > 0.9


def test_a_closed_room_constrains_every_direction_and_a_misfit_inflates_it():
    rng = np.random.default_rng(1)
    room = _walls([((-3, -2), (3, -2)), ((3, -2), (3, 2)), ((3, 2), (-3, 2)), ((-3, 2), (-3, -2)), ((0, 0.5), (1, 0.5))])
    T = se2_matrix(0.2, -0.1, math.radians(10))
    src, tgt = _pair(room, T, rng)
    good = registration_information(src, tgt, T)
    assert np.all(good.sigmas < [0.01, 0.01, 0.005])
    off = registration_information(src, tgt, se2_matrix(0.25, -0.05, math.radians(11)))  # 7 cm, 1 deg wrong
    assert off.rms_m > 3 * good.rms_m and np.all(off.sigmas > 2 * good.sigmas)


def test_too_few_pairs_gives_none():
    pts = np.zeros((5, 2))
    assert registration_information(pts, pts, np.eye(4)) is None
    far = _walls([((0, 0), (5, 0))])
    assert registration_information(far + [0, 50], far, np.eye(4)) is None


def _room():
    return _walls([((-3, -2), (3, -2)), ((3, -2), (3, 2)), ((3, 2), (-3, 2)), ((-3, 2), (-3, -2)), ((0, 0.5), (1, 0.5))])


def test_refinement_recovers_the_true_motion_from_a_few_centimetres_off():
    rng = np.random.default_rng(2)
    T = se2_matrix(0.4, -0.1, math.radians(8))
    src, tgt = _pair(_room(), T, rng, noise=0.02)  # a 3D lidar's 2 cm range noise (on both clouds)
    # a 3D cloud seen from the side: every wall point at three heights (what the xy projection collapses)
    src3 = np.vstack([np.column_stack([src, np.full(len(src), z)]) for z in (0.3, 1.0, 1.7)])
    tgt3 = np.vstack([np.column_stack([tgt, np.full(len(tgt), z)]) for z in (0.3, 1.0, 1.7)])
    start = se2_matrix(0.43, -0.08, math.radians(9))  # 3.6 cm and 1 degree off, as a chained front end can be
    got = refine_registration(src3, tgt3, start)
    d = np.linalg.inv(T) @ got
    assert math.hypot(d[0, 3], d[1, 3]) < 0.006 and abs(math.atan2(d[1, 0], d[0, 0])) < math.radians(0.1)  # noise-limited


def test_refinement_refuses_what_it_cannot_pair_or_a_runaway():
    room = _room()
    assert refine_registration(room + [0, 50], room, np.eye(4)) is None  # nothing within reach
    corridor = _walls([((-10, 1), (10, 1)), ((-10, -1), (10, -1))])
    assert refine_registration(corridor[::7], corridor, se2_matrix(0.0, 0.5, 0.0), max_corr_m=1.0) is None  # > 0.1 m away

