"""Negative evidence in object fusion: views that should have seen an object and did not (camera_view.py)."""

from __future__ import annotations

import numpy as np

from mapg_robot.mapping.camera_view import CameraView
from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.msgs.detections import Detection

T0 = 1_700_000_000_000_000_000
K = np.array([[80.0, 0, 80], [0, 80.0, 45], [0, 0, 1]])  # 160 x 90, the default profile's head camera
EYE = np.eye(4)


def wall(depth_m: float = 5.0) -> np.ndarray:
    return np.full((90, 160), depth_m, np.float32)


def test_a_view_sees_centres_in_the_image_in_range_large_enough_and_in_front_of_the_depth():
    view = CameraView(K, wall(5.0), EYE, max_range_m=10.0)
    c = np.array([[0.0, 0, 3.0],   # straight ahead, in front of the wall
                  [0.0, 0, 6.0],   # behind the wall (near side 5.65 m): hidden
                  [5.0, 0, 3.0],   # outside the field of view
                  [0.0, 0, 3.0],   # 5 cm: 1.3 px at 3 m, too small for a detector
                  [0.0, 0, -2.0],  # behind the camera
                  [0.0, 0, 5.3]])  # 0.8 m: its near side (5.3 - 0.57) is in front of the wall
    s = np.array([[0.5, 0.5, 0.5]] * 3 + [[0.05, 0.05, 0.05]] + [[0.5, 0.5, 0.5]] + [[0.8, 0.8, 0.8]])
    assert view(c, s).tolist() == [True, False, False, False, False, True]
    holes = wall(5.0)
    holes[40:50, 75:85] = np.nan  # no depth at the centre pixel: unknown, never a miss
    assert not CameraView(K, holes, EYE, 10.0)(c[:1], s[:1])[0]
    assert not CameraView(K, wall(5.0), EYE, 2.5)(c[:1], s[:1])[0]  # beyond the fusion's range


def test_a_view_works_in_the_depth_cameras_frame():
    T_depth_det = np.eye(4)
    T_depth_det[0, 3] = 4.0  # the detections' frame is 4 m to the depth camera's left
    assert CameraView(K, wall(), T_depth_det, 10.0)(np.array([[-4.0, 0, 3]]), np.array([[0.5, 0.5, 0.5]])).tolist() == [True]
    assert CameraView(K, wall(), T_depth_det, 10.0)(np.array([[0.0, 0, 3]]), np.array([[0.5, 0.5, 0.5]])).tolist() == [False]


def _det(x: float, z: float, score: float = 0.45) -> Detection:
    T = np.eye(4)
    T[:3, 3] = [x, 0.0, z]  # camera frame = map here (x right, z ahead; the box stands upright in map)
    return Detection([("sofa", score)], T, np.array([0.9, 1.5, 0.9]))


def _fuse(frames: list[list[Detection]], view) -> ObjectFusion:
    f = ObjectFusion()
    for k, dets in enumerate(frames):
        f.add_detections(T0 + k * 500_000_000, 0, EYE, EYE, dets, view=view)
    return f


def test_a_box_detected_twice_in_twelve_clear_views_is_not_output():
    view = CameraView(K, wall(8.0), EYE, 10.0)
    frames = [[_det(0.0, 3.0)], [_det(0.02, 3.01)]] + [[] for _ in range(10)]
    assert [o.label for o in _fuse(frames, view).objects()] == []
    assert len(_fuse(frames, None).objects()) == 1  # without a depth image nothing counts as missed
    hidden = CameraView(K, wall(1.0), EYE, 10.0)  # something in front of it: the views say nothing
    assert len(_fuse(frames, hidden).objects()) == 1


def test_an_object_the_detector_misses_now_and_then_stays():
    view = CameraView(K, wall(8.0), EYE, 10.0)
    frames = [[_det(0.0, 3.0, 0.8)] if k % 3 else [] for k in range(12)]  # detected in 8 of 12 views
    f = _fuse(frames, view)
    assert len(f.objects()) == 1 and f._tracks[0].misses == 3  # the view before the first detection knew of no track
