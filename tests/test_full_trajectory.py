"""Known answers for the full-rate trajectory (a pose per front-end step, mapping/full_trajectory.py)."""

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.mapping.full_trajectory import StepRecorder
from mapg_robot.msgs.geometry import se2_matrix


@dataclass
class _Kf:
    stamp_ns: int
    T_map_base: np.ndarray
    T_odom_base: np.ndarray


def test_steps_follow_their_keyframes_and_blend_the_correction_between_them():
    # odometry drives +x at 1 m/s; the optimiser moved keyframe 1 by +0.2 m in y
    kfs = [_Kf(0, se2_matrix(0, 0, 0), se2_matrix(0, 0, 0)), _Kf(2_000_000_000, se2_matrix(2, 0.2, 0), se2_matrix(2, 0, 0))]
    rec = StepRecorder()
    for t, kf in ((0, 0), (1_000_000_000, 0), (2_000_000_000, 1), (3_000_000_000, 1)):
        rec.add(t, se2_matrix(t * 1e-9, 0, 0), kf)
    stamps, xyt = rec.poses(kfs)
    assert stamps.tolist() == [0, 1_000_000_000, 2_000_000_000, 3_000_000_000]
    np.testing.assert_allclose(xyt[:, 0], [0, 1, 2, 3], atol=1e-12)
    # half-way between the keyframes: half the correction; at and after keyframe 1: all of it
    np.testing.assert_allclose(xyt[:, 1], [0, 0.1, 0.2, 0.2], atol=1e-12)
    rows = rec.tum(kfs)
    assert rows.shape == (4, 8) and np.allclose(rows[:, 7], 1.0)


def test_a_rotated_correction_rotates_the_step_about_the_map_origin():
    kfs = [_Kf(0, se2_matrix(0, 0, math.pi / 2), se2_matrix(0, 0, 0))]
    rec = StepRecorder()
    rec.add(5, se2_matrix(1.0, 0, 0.1), 0)
    _, xyt = rec.poses(kfs)
    np.testing.assert_allclose(xyt[0], [0.0, 1.0, math.pi / 2 + 0.1], atol=1e-12)


def test_an_empty_recorder_gives_no_rows():
    assert StepRecorder().tum([]).shape == (0, 8)
