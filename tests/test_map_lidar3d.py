"""3D lidar front end: PointCloud2 -> base_link, per-point time, KISS-ICP on a synthetic room."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.config.app import load_config
from mapg_robot.config.mapping_odom import KissIcpConfig
from mapg_robot.config.mapping_sensors import Lidar3DOdometryConfig
from mapg_robot.errors import CalibrationError
from mapg_robot.mapping.lidar3d import Lidar3DFrontEnd, kiss_timestamps, point_times_s, pointcloud2_to_frame
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from mapg_robot.msgs.geometry import header, se2_matrix
from mapg_robot.msgs.sensors import pointcloud2_from_numpy
from mapg_robot.msgs.typestore import msg_class

T0_NS = 1_700_000_000_000_000_000
REPO_CONFIGS = Path(__file__).resolve().parent.parent / "configs"
_CODES = {"<f4": 7, "<f8": 8, "<u4": 6, "<u2": 4, "|u1": 2}


def cloud_msg(fields: dict[str, np.ndarray], stamp_ns: int = T0_NS, frame_id: str = "lidar_3d_link"):
    """A PointCloud2 with arbitrary typed fields (to mimic Ouster / Velodyne / Livox layouts)."""
    n = len(next(iter(fields.values())))
    rec = np.empty(n, dtype=[(k, v.dtype.str) for k, v in fields.items()])
    for k, v in fields.items():
        rec[k] = v
    PointField = msg_class("sensor_msgs/msg/PointField")
    pf = [PointField(name=k, offset=rec.dtype.fields[k][1], datatype=_CODES[np.dtype(v.dtype).str], count=1)
          for k, v in fields.items()]
    return msg_class("sensor_msgs/msg/PointCloud2")(
        header=header(stamp_ns, frame_id), height=1, width=n, fields=pf, is_bigendian=False,
        point_step=rec.dtype.itemsize, row_step=rec.dtype.itemsize * n,
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8), is_dense=False)


def T_base_lidar() -> np.ndarray:
    return StaticTf(load_calibration("ai_worker")).T_base("lidar_3d_link")


# ---------------------------------------------------------------- synthetic room, ray cast


def room_scene():
    """An 8 x 6 x 3 m room with a few boxes (open3d RaycastingScene), map frame, floor at z = 0."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    boxes = [((-4, -3, 0), (8, 6, 3)),  # the room (hit from inside)
             ((1.5, 1.2, 0), (0.8, 0.6, 0.9)), ((-2.5, -2.0, 0), (1.2, 0.5, 2.0)), ((2.4, -1.8, 0), (0.5, 0.5, 1.2)),
             ((-1.0, 1.8, 0), (0.4, 1.2, 0.75)), ((-3.5, 0.5, 0), (0.3, 0.3, 2.5))]
    for (x, y, z), (sx, sy, sz) in boxes:
        mesh = o3d.geometry.TriangleMesh.create_box(sx, sy, sz).translate((x, y, z))
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene


def cast(scene, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    import open3d as o3d

    rays = o3d.core.Tensor(np.hstack([origins, dirs]).astype(np.float32))
    return scene.cast_rays(rays)["t_hit"].numpy().astype(np.float64)


def sweep(scene, pose_at, t0: float, T_bl: np.ndarray, rings: int = 32, cols: int = 512, period: float = 0.1):
    """Points in the lidar frame at each column's capture time and their times (s, relative to t0)."""
    el = np.radians(np.linspace(-25, 15, rings))
    az = 2 * np.pi * np.arange(cols) / cols
    d = np.stack([np.cos(az)[:, None] * np.cos(el), np.sin(az)[:, None] * np.cos(el),
                  np.broadcast_to(np.sin(el), (cols, rings))], axis=2)  # (cols, rings, 3)
    tau = period * np.arange(cols) / cols
    pts, times = [], []
    for j in range(cols):
        T_ml = pose_at(t0 + tau[j]) @ T_bl
        r = cast(scene, np.broadcast_to(T_ml[:3, 3], (rings, 3)), d[j] @ T_ml[:3, :3].T)
        ok = np.isfinite(r)
        pts.append(d[j][ok] * r[ok, None])
        times.append(np.full(ok.sum(), tau[j]))
    return np.concatenate(pts), np.concatenate(times)


def pose_fn(v: float = 0.6, w: float = 0.4):
    """Planar motion: forward at v m/s while turning at w rad/s, from (-1, -0.5)."""
    def at(t: float) -> np.ndarray:
        yaw = w * t
        x = -1.0 + (v / w) * np.sin(yaw)
        y = -0.5 + (v / w) * (1 - np.cos(yaw))
        return se2_matrix(x, y, yaw)
    return at


# ---------------------------------------------------------------- tests


def test_point_in_lidar_frame_lands_in_base_link():
    msg = pointcloud2_from_numpy(np.array([[1.0, 0.0, 0.0]]), T0_NS, "lidar_3d_link")
    frame = pointcloud2_to_frame(msg, T_base_lidar())
    assert frame.kind == "lidar3d" and frame.stamp_ns == T0_NS
    np.testing.assert_allclose(frame.points_base, [[1.0, 0.0, 1.7]], atol=1e-9)


def test_nonfinite_and_out_of_range_points_are_dropped_and_counted():
    fe = Lidar3DFrontEnd(Lidar3DOdometryConfig(kiss=KissIcpConfig(min_range=0.5, max_range=20.0, deskew=True)))
    xyz = np.array([[1, 0, 0], [np.nan, 0, 0], [np.inf, 1, 0], [0.1, 0, 0], [30, 0, 0], [0, 2, 0]], dtype=np.float32)
    msg = pointcloud2_from_numpy(xyz, T0_NS, "lidar_3d_link", time_s=np.array([0, .01, .02, .03, .04, np.nan]))
    frame = fe.frame_from_msg(msg, StaticTf(load_calibration("ai_worker")))
    np.testing.assert_allclose(frame.points_base, [[1.0, 0.0, 1.7]])
    assert fe.stats.points_nonfinite == 3 and fe.stats.points_out_of_range == 2


def test_time_fields_of_common_drivers():
    stamp = T0_NS + 250_000_000
    xyz = {a: np.zeros(3, np.float32) for a in "xyz"}
    expect = np.array([0.0, 0.05, 0.0999])
    velodyne = cloud_msg({**xyz, "time": expect.astype(np.float32)}, stamp)
    ouster = cloud_msg({**xyz, "t": (expect * 1e9).round().astype(np.uint32)}, stamp)
    hesai = cloud_msg({**xyz, "timestamp": stamp * 1e-9 + expect}, stamp)
    livox = cloud_msg({**xyz, "timestamp": (stamp + expect * 1e9).astype(np.float64)}, stamp)
    cfg0 = Lidar3DOdometryConfig(kiss=KissIcpConfig(min_range=0.0))
    for msg in (velodyne, ouster, hesai, livox):
        t = pointcloud2_to_frame(msg, np.eye(4), cfg0).time_s
        np.testing.assert_allclose(t, expect, atol=2e-6)
    livox_offset = cloud_msg({**xyz, "offset_time": (expect * 1e9).astype(np.uint32), "tag": np.zeros(3, np.uint8)}, stamp)
    np.testing.assert_allclose(pointcloud2_to_frame(livox_offset, np.eye(4), cfg0).time_s, expect, atol=1e-9)
    # a field `auto` does not know, named by configuration (float64 microseconds)
    custom = cloud_msg({**xyz, "ts": expect * 1e6}, stamp)
    cfg = Lidar3DOdometryConfig(time_field="ts", time_unit="us", kiss=KissIcpConfig(min_range=0.0))
    np.testing.assert_allclose(pointcloud2_to_frame(custom, np.eye(4), cfg).time_s, expect, atol=1e-9)
    assert pointcloud2_to_frame(custom, np.eye(4), cfg0).time_s is None  # no known field: no deskew
    np.testing.assert_allclose(point_times_s(np.array([5.0, 7.0]), False, 0, unit="ms"), [0.005, 0.007])


def test_kiss_timestamps_are_normalised_to_the_last_point():
    ts, t_ref = kiss_timestamps(np.array([0.02, 0.07, 0.12]))
    np.testing.assert_allclose(ts, [0.0, 0.5, 1.0])
    assert t_ref == pytest.approx(0.12)
    assert kiss_timestamps(np.zeros(4)) is None  # global shutter: no deskew


def test_missing_extrinsic_names_the_frame():
    msg = pointcloud2_from_numpy(np.ones((3, 3)), T0_NS, "os_sensor")
    with pytest.raises(CalibrationError, match="os_sensor"):
        Lidar3DFrontEnd().frame_from_msg(msg, StaticTf(load_calibration("ai_worker")))
    with pytest.raises(CalibrationError, match="os_sensor"):
        Lidar3DFrontEnd().frame_from_msg(msg, StaticTf())


def test_empty_and_all_nan_frames_fall_back_on_the_wheel_prior():
    wheel = PoseBuffer()
    for k in range(40):
        wheel.add(T0_NS + k * 25_000_000, se2_matrix(0.02 * k, 0.0, 0.0))
    fe = Lidar3DFrontEnd(Lidar3DOdometryConfig(kiss=KissIcpConfig(min_range=0.0, deskew=True)), wheel)
    tf = StaticTf(load_calibration("ai_worker"))
    empty = pointcloud2_from_numpy(np.zeros((0, 3)), T0_NS, "lidar_3d_link")
    nans = pointcloud2_from_numpy(np.full((50, 3), np.nan), T0_NS + 100_000_000, "lidar_3d_link")
    steps = [fe.process(fe.frame_from_msg(m, tf)) for m in (empty, nans)]
    assert [s.ok for s in steps] == [False, False]
    np.testing.assert_allclose(steps[1].T_odom_base[:3, 3], [0.08, 0.0, 0.0], atol=1e-9)
    assert steps[1].sigma_xyz_yaw[0] > Lidar3DOdometryConfig().sigma_xyz_yaw[0]
    assert fe.stats.empty_frames == 2 and fe.stats.points_nonfinite == 50 and fe.stats.fallback == 2
    assert fe.process(fe.frame_from_msg(empty, tf)) is None and fe.stats.out_of_order == 1  # stamp repeated


@pytest.mark.parametrize("use_wheel_prior", [True, False])
def test_kiss_front_end_recovers_a_known_motion_in_a_synthetic_room(use_wheel_prior: bool):
    scene, T_bl, truth = room_scene(), T_base_lidar(), pose_fn()
    wheel = PoseBuffer()
    T_start = truth(0.0)
    for k in range(0, 130):  # wheel odometry at 100 Hz, 2 % scale error (a realistic prior)
        t = 0.01 * k
        D = np.linalg.inv(T_start) @ truth(t)
        D[:2, 3] *= 1.02
        wheel.add(T0_NS + int(t * 1e9), D)
    preset = load_config(REPO_CONFIGS / "mapping_lidar3d.yaml", environ={}).mapping.sensors.lidar3d
    cfg = preset.model_copy(update={"use_wheel_prior": use_wheel_prior, "crop_z_base": (0.2, 2.7)})
    fe = Lidar3DFrontEnd(cfg, wheel)
    tf = StaticTf(load_calibration("ai_worker"))
    steps = []
    for k in range(12):  # 1.2 s: 0.7 m and 27 degrees, every sweep distorted by the motion
        pts, tau = sweep(scene, truth, 0.1 * k, T_bl)
        msg = pointcloud2_from_numpy(pts, T0_NS + k * 100_000_000, "lidar_3d_link", time_s=tau)
        steps.append(fe.process(fe.frame_from_msg(msg, tf)))
    assert all(s.ok for s in steps) and len(steps[-1].points_base) > 100
    last = steps[-1]
    t_last = (last.stamp_ns - T0_NS) * 1e-9  # the registered pose is at the sweep's last point
    assert t_last == pytest.approx(1.1 + 0.1 * 511 / 512, abs=1e-6)
    T_true = np.linalg.inv(T_start) @ truth(t_last)
    first_true = np.linalg.inv(T_start) @ truth((steps[0].stamp_ns - T0_NS) * 1e-9)
    # the front end starts at the wheel pose of the first frame: compare motion since then
    D_est = np.linalg.inv(steps[0].T_odom_base) @ last.T_odom_base
    D_true = np.linalg.inv(first_true) @ T_true
    # Without the wheels the first sweep (taken at full speed) cannot be deskewed and the local
    # map starts distorted: ~1.3 cm and 1 degree over 0.7 m; with them, the wheel motion over
    # that sweep deskews it (KissFrontEnd._prior).
    assert np.linalg.norm(D_est[:3, 3] - D_true[:3, 3]) < (0.01 if use_wheel_prior else 0.02)
    for s in steps:  # and no step on the way is far off (KISS-ICP's per-sweep noise here: 3-15 mm)
        Dt = np.linalg.inv(first_true) @ np.linalg.inv(T_start) @ truth((s.stamp_ns - T0_NS) * 1e-9)
        De = np.linalg.inv(steps[0].T_odom_base) @ s.T_odom_base
        assert np.linalg.norm(De[:2, 3] - Dt[:2, 3]) < 0.03
    yaw_err = np.arctan2(D_est[1, 0], D_est[0, 0]) - np.arctan2(D_true[1, 0], D_true[0, 0])
    assert abs(np.degrees(yaw_err)) < (0.3 if use_wheel_prior else 1.5)
