"""Known answers for the registration covariance from the fit (mapping/fit_information.py)."""

import math

import numpy as np

from mapg_robot.mapping.fit_information import registration_information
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
