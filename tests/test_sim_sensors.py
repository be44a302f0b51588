"""Simulated sensors against known answers: walls at exactly 3.00 m, z-depth, motion distortion."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.config.robot import Lidar2DConfig
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.sim.camera import Intrinsics, measure_depth, pixel_rays, render
from mapg_robot.sim.lidar import ScanGeometry, SweepGeometry, cast_scan, cast_sweep, measure_ranges
from mapg_robot.sim.scene import KIND_WALL, Scene, Surface, box_mesh

SIGMA = 0.01


def _wall(lo, hi) -> Surface:
    return Surface(*box_mesh(np.array(lo, float), np.array(hi, float)), KIND_WALL, (0.8, 0.8, 0.8))


def _still(x=0.0, y=0.0, yaw=0.0):
    return lambda t: np.tile([x, y, yaw], (len(np.atleast_1d(t)), 1))


@pytest.fixture(scope="module")
def calib():
    return load_calibration("ai_worker")


@pytest.mark.parametrize("frame, side", [("lidar_l_link", 1.0), ("lidar_r_link", -1.0)])
def test_2d_lidar_range_to_a_wall_at_3m(calib, frame, side):
    T_base_lidar = calib.T("base_link", frame)
    y_lidar = T_base_lidar[1, 3]
    face = y_lidar + side * 3.00  # the wall face is 3.00 m from the lidar along its +x (base +-y)
    lo, hi = (face, face + 0.1) if side > 0 else (face - 0.1, face)
    scene = Scene([_wall([-20, lo, -1], [20, hi, 3])])
    cfg = Lidar2DConfig(topic="/scan", frame_id=frame)
    geom = ScanGeometry.from_fov(cfg.fov_deg, cfg.beams, cfg.rate_hz)
    assert geom.angle_min == pytest.approx(-np.radians(135)) and geom.count == 540
    assert geom.angle_min + geom.angle_increment * (geom.count - 1) == pytest.approx(np.radians(135))
    r_true, _ = cast_scan(scene, _still(), 0.0, T_base_lidar, geom, cfg.range_min, cfg.range_max)
    a = geom.angles
    front = np.abs(a) < np.radians(60)
    np.testing.assert_allclose(r_true[front], 3.00 / np.cos(a[front]), atol=2e-5)
    assert np.all(np.isinf(r_true[np.abs(a) > np.radians(95)]))  # beams pointing away from the wall
    r = measure_ranges(r_true, SIGMA, 2.0 ** -10, np.random.default_rng(1))
    center = int(np.argmin(np.abs(a)))
    assert abs(r[center] - 3.00 / np.cos(a[center])) <= 3 * SIGMA + 2.0 ** -10
    err = r[front] - 3.00 / np.cos(a[front])
    assert abs(err.mean()) < 0.003 and 0.7 * SIGMA < err.std() < 1.3 * SIGMA


def test_2d_lidar_is_shadowed_by_the_robot_body(calib):
    T = calib.T("base_link", "lidar_l_link")
    room = [_wall([-5, -5, -1], [5, -4.9, 3]), _wall([-5, 4.9, -1], [5, 5, 3]),
            _wall([-5, -5, -1], [-4.9, 5, 3]), _wall([4.9, -5, -1], [5, 5, 3])]
    scene = Scene(room)
    geom = ScanGeometry.from_fov(270.0, 540, 10.0)
    free, _ = cast_scan(scene, _still(), 0.0, T, geom, 0.05, 20.0)
    r, gid = cast_scan(scene, _still(), 0.0, T, geom, 0.05, 20.0, body_radius=0.22, footprint_radius=0.44)
    a = np.degrees(geom.angles)
    assert np.all(np.isfinite(free))  # the closed room answers every beam ...
    body_dir = np.degrees(np.arctan2(-T[1, 3], -T[0, 3])) - 90.0  # toward base_link, in the lidar frame
    half = np.degrees(np.arcsin(0.22 / np.hypot(T[0, 3], T[1, 3])))
    shadow = np.abs((a - body_dir + 180) % 360 - 180) < half - 2
    assert shadow.any() and np.all(np.isinf(r[shadow])) and np.all(gid[shadow] == scene.miss)
    assert np.all(np.isfinite(r[np.abs(a) < 90]))  # ... and this lidar sees its own side


def _camera_looking_along_x(x=0.0, y=0.0, z=1.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # cols: x right, y down, z fwd
    T[:3, 3] = (x, y, z)
    return T


def test_camera_z_depth_to_a_wall_at_3m():
    scene = Scene([_wall([3.0, -20, -20], [3.1, 20, 20])])
    intr = Intrinsics.from_hfov(160, 90, 102.0)
    assert intr.fx == pytest.approx(0.5 * 160 / np.tan(np.radians(51)))
    frame = render(scene, _camera_looking_along_x(), intr)
    np.testing.assert_allclose(frame.depth_m, 3.00, atol=1e-5)  # z-depth, every pixel
    ray = pixel_rays(intr)[0, 0]
    ray_length = 3.00 * np.linalg.norm(ray)
    assert ray_length > 4.0  # the corner pixel's ray is much longer than its depth
    assert frame.points_map(np.ones((90, 160), bool))[:, 0] == pytest.approx(3.00, abs=1e-5)
    base, quad = 0.003, 0.004
    sigma = base + quad * 9.0
    mm = measure_depth(frame.depth_m, base, quad, 0.0, 0.1, 15.0, "16UC1", np.random.default_rng(3))
    assert mm.dtype == np.uint16 and abs(int(mm[45, 80]) - 3000) <= 3 * sigma * 1000 + 1
    m = measure_depth(frame.depth_m, base, quad, 0.0, 0.1, 15.0, "32FC1", np.random.default_rng(3), block=1)
    assert m.dtype == np.float32 and abs(m.mean() - 3.0) < 0.005 and 0.8 * sigma < m.std() < 1.2 * sigma
    far = measure_depth(frame.depth_m, base, quad, 0.0, 0.1, 2.5, "32FC1", np.random.default_rng(3))
    assert np.all(np.isnan(far))  # beyond the depth range -> invalid
    assert np.all(measure_depth(frame.depth_m, base, quad, 0.0, 0.1, 2.5, "16UC1", np.random.default_rng(3)) == 0)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (90, 160, 3) and frame.rgb.min() > 0


def test_camera_sees_nothing_behind_it():
    scene = Scene([_wall([-3.1, -20, -20], [-3.0, 20, 20])])
    frame = render(scene, _camera_looking_along_x(), Intrinsics.from_hfov(64, 36, 90.0))
    assert np.all(np.isinf(frame.depth_m)) and np.all(frame.gid == scene.miss)


def test_3d_lidar_motion_distortion_and_per_point_time():
    v = 1.0  # m/s along map x, toward a wall at x = 5
    scene = Scene([_wall([5.0, -50, -50], [5.1, 50, 50])])
    pose_fn = lambda t: np.stack([v * np.atleast_1d(t), np.zeros_like(np.atleast_1d(t)),  # noqa: E731
                                  np.zeros_like(np.atleast_1d(t))], axis=1)
    T_base_lidar = se2_matrix(0.0, 0.0, 0.0, 1.7)
    geom = SweepGeometry.make(16, (-15.0, 15.0), 512, 10.0)
    pts, inten, time_s, ring = cast_sweep(scene, pose_fn, 0.0, T_base_lidar, geom, 0.3, 50.0, 0.0, 0.0,
                                          np.random.default_rng(0))
    assert len(pts) > 0 and np.all((time_s >= 0) & (time_s < 0.1)) and set(np.unique(ring)) == set(range(16))
    assert np.all(inten > 0)
    # raw points (sensor frame at capture time): the last columns see the wall closer than the first
    early, late = time_s < 0.01, time_s > 0.09
    moved = v * (time_s[late].mean() - time_s[early].mean())
    assert moved > 0.08
    assert pts[early, 0].mean() - pts[late, 0].mean() == pytest.approx(moved, abs=1e-3)
    # deskewed with each point's own time they all lie on the wall plane
    x_map = pts[:, 0] + v * time_s
    np.testing.assert_allclose(x_map, 5.0, atol=1e-4)
