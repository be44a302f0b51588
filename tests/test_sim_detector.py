"""Simulated detector: only objects actually visible in the camera frustum are detected."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.config.sim import DetectorConfig
from mapg_robot.sim.camera import Intrinsics, render
from mapg_robot.sim.catalog import COLORS, category
from mapg_robot.sim.detector import detect, perfect_detector
from mapg_robot.sim.objects import SimObject
from mapg_robot.sim.scene import KIND_FLOOR, KIND_OBJECT, KIND_WALL, Scene, Surface, box_mesh, merge


def _obj(oid: str, key: str, x: float, y: float, yaw: float) -> SimObject:
    c = category(key)
    return SimObject(oid, c, c.colors[0], (x, y, c.size[2] / 2), c.size, yaw, "room_1")


def _scene(objects, walls=()):
    surfaces = [Surface(*box_mesh(np.array([-20.0, -20, -0.05]), np.array([20.0, 20, 0.0])), KIND_FLOOR, (0.5, 0.4, 0.3))]
    surfaces += [Surface(*box_mesh(np.array(lo, float), np.array(hi, float)), KIND_WALL, (0.9, 0.9, 0.9)) for lo, hi in walls]
    for i, o in enumerate(objects):
        v, t = merge([box_mesh(b[0], b[1]) for b in o.part_boxes()])
        T = o.T_map_obj
        surfaces.append(Surface(v @ T[:3, :3].T + T[:3, 3], t, KIND_OBJECT, COLORS[o.color], i))
    return Scene(surfaces)


def _cam(z=1.2, pitch_down=0.3) -> np.ndarray:
    """Optical frame at (0, 0, z) looking along map +x, tilted down by `pitch_down` rad."""
    c, s = np.cos(pitch_down), np.sin(pitch_down)
    fwd, right = np.array([c, 0.0, -s]), np.array([0.0, -1.0, 0.0])
    down = np.cross(fwd, right)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, down, fwd], axis=1)
    T[:3, 3] = (0.0, 0.0, z)
    return T


OBJECTS = (
    _obj("fridge_1", "fridge", 3.0, 0.3, np.pi),          # in view, facing the camera
    _obj("sofa_1", "sofa", -3.0, 0.0, 0.0),               # behind the camera
    _obj("bookshelf_1", "bookshelf", 0.5, 4.0, -np.pi / 2),  # beside the camera, outside the 102 deg FOV
    _obj("plant_1", "plant", 6.0, 0.3, 0.0),              # hidden behind the fridge
)
INTR = Intrinsics.from_hfov(160, 90, 102.0)


@pytest.fixture(scope="module")
def frame():
    scene = _scene(OBJECTS, walls=[([5.0, -0.6, 0.0], [5.1, 1.2, 2.5])])
    return scene, render(scene, _cam(), INTR)


def test_perfect_detector_reports_exactly_the_visible_object(frame):
    scene, f = frame
    dets = detect(f, scene, OBJECTS, perfect_detector(), np.random.default_rng(0))
    assert [d.label for d in dets] == ["fridge"]
    T_map_box = f.T_map_cam @ dets[0].T_frame_box
    np.testing.assert_allclose(T_map_box, OBJECTS[0].T_map_obj, atol=1e-9)
    np.testing.assert_allclose(dets[0].size_xyz, OBJECTS[0].size)
    front_map = T_map_box[:3, 0]
    assert front_map @ np.array([-1.0, 0.0, 0.0]) > 0.99  # box +x = the fridge's door, toward the camera


def test_noisy_detector_never_sees_what_is_out_of_view(frame):
    scene, f = frame
    cfg = DetectorConfig(false_positives_per_frame=0.0)
    rng = np.random.default_rng(42)
    seen = []
    for _ in range(200):
        dets = detect(f, scene, OBJECTS, cfg, rng)
        seen.append(len(dets))
        for d in dets:
            labels = {h[0] for h in d.hypotheses}
            assert labels & ({"fridge"} | set(OBJECTS[0].category.synonyms) | set(OBJECTS[0].category.confusable))
            assert d.T_frame_box[2, 3] > 0  # in front of the optical center
            scores = [h[1] for h in d.hypotheses]
            assert scores == sorted(scores, reverse=True) and 0 < scores[0] <= 1
            err = np.linalg.norm(f.T_map_cam[:3, :3] @ d.T_frame_box[:3, 3] + f.T_map_cam[:3, 3]
                                 - np.asarray(OBJECTS[0].center))
            assert err < 0.5
    rate = np.mean(seen)
    assert abs(rate - (1 - cfg.miss_prob)) < 0.08


def test_false_positives_sit_on_visible_surfaces(frame):
    scene, f = frame
    cfg = DetectorConfig(false_positives_per_frame=3.0, miss_prob=1.0)
    rng = np.random.default_rng(5)
    n = 0
    for _ in range(20):
        for d in detect(f, scene, OBJECTS, cfg, rng):
            n += 1
            assert d.T_frame_box[2, 3] > 0 and d.hypotheses[0][1] < 0.6
    assert n > 20
