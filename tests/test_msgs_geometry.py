"""Known answers for the rotation helpers in mapg_robot.msgs.geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.msgs.geometry import quaternion_xyzw


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, math.pi / 2, math.pi, -math.pi, math.pi - 1e-9])
def test_quaternion_of_a_yaw(yaw: float):
    R = Rotation.from_euler("z", yaw).as_matrix()
    q = quaternion_xyzw(R)
    expected = np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    expected = -expected if expected[3] < 0 else expected
    assert q == pytest.approx(expected, abs=1e-12) and q[3] >= 0


def test_quaternion_matches_scipy_on_random_and_half_turn_rotations():
    rots = list(Rotation.random(500, random_state=3)) + [Rotation.from_euler(a, math.pi) for a in "xyz"]
    for r in rots:
        q, p = quaternion_xyzw(r.as_matrix()), r.as_quat()
        assert min(np.abs(q - p).max(), np.abs(q + p).max()) < 1e-12
        assert np.linalg.norm(q) == pytest.approx(1.0)
