"""Known answers for the face test of the point-to-line fit (fit_information.refine_registration's `faces`,
facing_share): a revisit from the other side of a thin wall must not pair the wall's two faces."""

import math

import numpy as np

from mapg_robot.mapping.fit_information import facing_share, refine_registration
from mapg_robot.msgs.geometry import se2_matrix
from tests.test_fit_information import _walls

# i (the target's sensor) at the origin north of a 9 cm wall along y = -1.5; j south of it, 3 m away
TRUTH = se2_matrix(0.6, -2.9, math.radians(4))
FACE_I = _walls([((-3.0, -1.455), (3.0, -1.455))])  # the wall's north face: i sees it
FACE_J = _walls([((-3.0, -1.545), (3.0, -1.545))])  # its south face: j sees it
# both see the room's end walls from inside (x = -3.5 and a slanted one east: they pin x and yaw, and y
# only weakly, so that the wall's faces decide where j is across it)
SHARED = _walls([((-3.5, -4.5), (-3.5, 1.5)), ((3.3, -4.5), (3.7, 1.5))])


def _in_j(world: np.ndarray) -> np.ndarray:
    Tinv = np.linalg.inv(TRUTH)
    return world @ Tinv[:2, :2].T + Tinv[:2, 3]


def _clouds(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    src = _in_j(np.vstack([SHARED, FACE_J]))
    tgt = np.vstack([SHARED, FACE_I])
    return src + rng.normal(0, 0.005, src.shape), tgt + rng.normal(0, 0.005, tgt.shape)


def _error(T: np.ndarray) -> np.ndarray:
    d = np.linalg.inv(TRUTH) @ T
    return np.array([d[0, 3], d[1, 3], math.atan2(d[1, 0], d[0, 0])])


def test_the_two_faces_of_a_wall_seen_from_its_two_sides_do_not_pair():
    src, tgt = _clouds()
    start = TRUTH @ se2_matrix(0.01, 0.02, math.radians(0.3))
    paired = _error(refine_registration(src, tgt, start, faces=False))
    assert math.hypot(*paired[:2]) > 0.04  # the wall's thickness pulls j across it
    faced = _error(refine_registration(src, tgt, start))
    assert math.hypot(*faced[:2]) < 0.01 and abs(faced[2]) < math.radians(0.2)


def test_facing_share_leaves_out_what_only_the_other_face_explains():
    src, tgt = _clouds(1)
    share = facing_share(src, tgt, TRUTH)
    shared = len(SHARED) / (len(SHARED) + len(FACE_J))  # the end walls: what both sensors see of one surface
    assert abs(share - shared) < 0.03
    # where the faces pair (j pulled 9 cm across the wall), they are within reach but faced away
    across = TRUTH @ se2_matrix(0.0, 0.09, 0.0)
    assert facing_share(src, tgt, across) < shared + 0.03
    # j north of the wall as well, 0.7 m from i: the same faces, every point counts
    north = se2_matrix(0.5, -0.4, math.radians(4))
    Tinv = np.linalg.inv(north)
    same_side = np.vstack([SHARED, FACE_I]) @ Tinv[:2, :2].T + Tinv[:2, 3]
    assert facing_share(same_side, tgt, north) > 0.97
