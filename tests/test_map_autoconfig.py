"""Self-configuration of `mapg map`: known answers of choose_sensors on synthetic sensor lists, and
`mapg map` without -c on a small single-laser log written here."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mapg_robot.config.app import load_config
from mapg_robot.errors import MapgError
from mapg_robot.mapping.autoconfig import (
    CameraInfoInfo,
    CloudInfo,
    ImageInfo,
    LaserInfo,
    LogSensors,
    OdomInfo,
    choose_sensors,
    explicit_paths,
    inspect_log,
)
from mapg_robot.msgs.geometry import se2_matrix
from tests.conftest import REPO, T0_NS

MAPG = [sys.executable, "-m", "mapg_robot"]
LASER, ODOM, TF = "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"


def _cfg(path=None, env=None):
    return load_config(path, environ=env or {})


def _laser(topic="/scan", frame="laser", beams=180, fov_deg=180.0, rate=5.0, range_max=50.0, valid=20):
    inc = np.radians(fov_deg) / beams
    return LaserInfo(topic, frame, beams, -np.radians(fov_deg) / 2, -np.radians(fov_deg) / 2 + inc * (beams - 1), inc,
                     0.0, range_max, rate, 20, valid, 10.0 if valid else None)


def _sensors(*, lasers=(), clouds=(), images=(), infos=(), odom=True, static=None, extra=None) -> LogSensors:
    s = LogSensors("synthetic")
    if odom:
        s.topics["/odom"] = ODOM
        s.odometry.append(OdomInfo("/odom", "odom", "base_link", 20.0, 5))
    for l in lasers:
        s.topics[l.topic] = LASER
        s.lasers.append(l)
    for c in clouds:
        s.topics[c.topic] = "sensor_msgs/msg/PointCloud2"
        s.clouds.append(c)
    for i in images:
        s.topics[i.topic] = "sensor_msgs/msg/Image"
        s.images.append(i)
    for i in infos:
        s.topics[i.topic] = "sensor_msgs/msg/CameraInfo"
        s.camera_infos.append(i)
    for child, (parent, T) in (static or {}).items():
        s.tf_static[child] = (parent, T)
    if s.tf_static:
        s.topics["/tf_static"] = TF
    s.topics.update(extra or {})
    return s


def _T(x=0.0, y=0.0, yaw=0.0, z=0.0):
    return se2_matrix(x, y, yaw, z)


# ----------------------------------------------------------------------------------- known answers
def test_single_scan_is_scan2d_on_it():
    cfg = _cfg()
    s = _sensors(lasers=[_laser()], static={"laser": ("base_link", _T(0.1))})
    c = choose_sensors(s, cfg)
    assert not c.kept and c.frontend == "scan2d" and c.topics == ["/scan"] and c.odometry == "/odom"
    assert c.summary == ("auto: scan2d on /scan (180 beams, 180°, 5.0 Hz, frame laser via /tf_static), wheel odometry "
                         "/odom; configured /scan_left, /scan_right are not in the log")
    sc = c.config.mapping.odom.scan2d
    assert sc.topics == ["/scan"] and sc.rate_hz == pytest.approx(5.0) and sc.pair_tolerance() == pytest.approx(0.101)
    assert [l.topic for l in c.config.robot.lidars_2d] == ["/scan"] and c.config.robot.lidars_2d[0].frame_id == "laser"
    assert c.config.robot.camera is None  # the AI Worker's head camera is not in the log
    # range_max 50 m: KISS-ICP and the grid keep their 20 m caps; pose-graph settings untouched
    assert c.config.mapping.odom.kiss.max_range == 20.0 and c.config.mapping.maps.occupancy.max_range_m == 20.0
    assert c.config.mapping.pose_graph == cfg.mapping.pose_graph
    # the caller's config is not modified
    assert cfg.mapping.odom.scan2d.topics == [] and cfg.robot.camera is not None and c.config is not cfg


def test_two_mounted_scans_are_merged_and_an_unmounted_one_is_left_out():
    s = _sensors(lasers=[_laser("/front/scan", "front_laser", 720, 270.0, 15.0, 30.0),
                         _laser("/rear/scan", "rear_laser", 720, 270.0, 15.0, 30.0),
                         _laser("/tilt/scan", "tilt_laser", 360, 180.0, 40.0, 30.0)],
                 static={"front_laser": ("base_link", _T(0.3, 0.2, 0.78)), "rear_laser": ("base_link", _T(-0.3, -0.2, -2.3))})
    c = choose_sensors(s, _cfg())
    assert c.topics == ["/front/scan", "/rear/scan"]
    assert c.config.mapping.odom.scan2d.topics == ["/front/scan", "/rear/scan"]
    assert c.config.mapping.odom.scan2d.rate_hz == pytest.approx(15.0)
    assert any("/tilt/scan is not used" in n for n in c.notes)
    assert not c.assumed_mounts


def test_pointcloud_only_is_lidar3d():
    cloud = CloudInfo("/ouster/points", "os_sensor", ["x", "y", "z", "intensity", "t"], "t", 16 * 1024, 10.0, 5, 5,
                      18.0, 16, 1024)
    s = _sensors(clouds=[cloud], static={"os_sensor": ("base_link", _T(z=0.8))})
    c = choose_sensors(s, _cfg())
    assert c.frontend == "lidar3d" and c.topics == ["/ouster/points"]
    assert c.config.mapping.odom.frontend == "lidar3d"
    assert c.config.robot.lidar_3d.topic == "/ouster/points" and c.config.robot.lidar_3d.frame_id == "os_sensor"
    assert c.config.mapping.sensors.lidar3d.kiss.max_range == 20.0  # from the returns, not KISS-ICP's outdoor 100 m
    assert "auto: lidar3d on /ouster/points (16x1024 points, 10.0 Hz, time field t, frame os_sensor via /tf_static)" \
        in c.summary


def test_depth_and_camera_info_is_rgbd():
    depth = ImageInfo("/camera/depth/image_rect_raw", "camera_depth_optical_frame", "16UC1", 848, 480, 15.0, 3, 3)
    info = CameraInfoInfo("/camera/depth/camera_info", "camera_depth_optical_frame", 848, 480)
    s = _sensors(images=[depth], infos=[info], static={"camera_depth_optical_frame": ("base_link", _T(0.2, z=1.0))})
    c = choose_sensors(s, _cfg())
    assert c.frontend == "rgbd" and c.topics == ["/camera/depth/image_rect_raw", "/camera/depth/camera_info"]
    cam = c.config.robot.camera
    assert cam.depth_topic == "/camera/depth/image_rect_raw" and cam.info_topic == "/camera/depth/camera_info"
    assert cam.depth_encoding == "16UC1" and cam.frame_id == "camera_depth_optical_frame"
    assert c.config.mapping.sensors.rgbd.use_color is False and c.config.mapping.sensors.rgbd.method == "kiss"
    assert any("no colour image" in n for n in c.notes)
    # a depth camera without a mount is refused: an optical frame (z forward) is never the base frame
    bare = _sensors(images=[depth], infos=[info])
    with pytest.raises(MapgError, match="the depth camera /camera/depth/image_rect_raw has no mount"):
        choose_sensors(bare, _cfg())


def test_ai_worker_default_log_keeps_the_config():
    cfg = _cfg()
    s = inspect_log(REPO / "logs" / "default.mcap")
    assert {l.topic for l in s.lasers} == {"/scan_left", "/scan_right"} and s.sampled_messages < 200
    assert s.mount("lidar_l_link", "base_link")[0] == "tf_static"
    left = next(l for l in s.lasers if l.topic == "/scan_left")
    assert left.beams == 540 and left.rate_hz == pytest.approx(10.0, rel=0.02) and left.range_max == pytest.approx(20.0)
    c = choose_sensors(s, cfg)
    assert c.kept and c.config is cfg and c.overrides == {} and c.notes == []
    assert c.summary == "auto: configured scan2d on /scan_left, /scan_right (all in the log), wheel odometry /odom"


def test_preset_values_are_kept():
    intel = _cfg(REPO / "configs" / "mapping_intel.yaml")
    s = _sensors(lasers=[_laser()], static={"laser": ("base_link", _T())})
    c = choose_sensors(s, intel)
    assert c.kept and c.config is intel and c.config.mapping.pose_graph.noise.wheel_xy_per_m == 0.1
    # a user value is never overridden by a data-implied default: an 8 m laser would lower max_range...
    short = _sensors(lasers=[_laser(range_max=8.0)], static={"laser": ("base_link", _T(0.2))})
    auto = choose_sensors(short, _cfg())
    assert auto.config.mapping.odom.kiss.max_range == pytest.approx(0.99 * 8.0 - 0.2)
    assert auto.config.mapping.maps.occupancy.max_range_m == pytest.approx(0.99 * 8.0)
    # ... unless the user set it (MAPG_* here), and the rate the same
    env = {"MAPG_MAPPING__ODOM__KISS__MAX_RANGE": "6.5", "MAPG_MAPPING__ODOM__SCAN2D__RATE_HZ": "12"}
    kept = choose_sensors(short, _cfg(env=env))
    assert kept.config.mapping.odom.kiss.max_range == 6.5 and kept.config.mapping.odom.scan2d.rate_hz == 12.0
    assert kept.config.mapping.odom.scan2d.topics == ["/scan"]


def test_explicit_topics_that_are_absent_are_one_sentence_not_a_guess():
    s = _sensors(lasers=[_laser()], static={"laser": ("base_link", _T())})
    with pytest.raises(MapgError, match=r"configured lidar3d input /points \(robot.lidar_3d, set in the config\)"):
        choose_sensors(s, _cfg(env={"MAPG_ROBOT__LIDAR_3D__TOPIC": "/points", "MAPG_MAPPING__ODOM__FRONTEND": "lidar3d"}))
    # a front end named on the command line (mapg map --frontend) limits the choice to it
    cfg = _cfg()
    cfg.mapping.odom.frontend = "lidar3d"
    with pytest.raises(MapgError, match="no PointCloud2 for the lidar3d front end"):
        choose_sensors(s, cfg, explicit=explicit_paths(cfg) | {"mapping.odom.frontend"})


def test_no_range_sensor_is_the_sentence():
    s = _sensors(extra={"/imu": "sensor_msgs/msg/Imu"})
    with pytest.raises(MapgError) as exc:
        choose_sensors(s, _cfg())
    assert str(exc.value) == "topics: /odom (Odometry), /imu (Imu): no range sensor"


def test_no_odometry_is_a_note():
    s = _sensors(lasers=[_laser()], odom=False, static={"laser": ("base_link", _T())})
    c = choose_sensors(s, _cfg())
    assert c.odometry is None and "no wheel odometry" in c.summary
    assert any(n.startswith("no wheel odometry (nav_msgs/Odometry) in the log") for n in c.notes)
    # another Odometry topic is used (its child frame is the base)
    s2 = _sensors(lasers=[_laser()], odom=False, static={"laser": ("base_link", _T())})
    s2.topics["/wheel/odometry"] = ODOM
    s2.odometry.append(OdomInfo("/wheel/odometry", "odom", "base_link", 50.0, 5))
    c2 = choose_sensors(s2, _cfg())
    assert c2.odometry == "/wheel/odometry" and c2.config.robot.topics.odom == "/wheel/odometry"


def test_unmounted_laser_is_used_at_the_base_with_a_note():
    from mapg_robot.calibration import load_calibration

    calib = load_calibration("ai_worker")
    s = _sensors(lasers=[_laser("/base_scan", "base_laser_link")])
    c = choose_sensors(s, _cfg(), calibration=calib)
    assert c.assumed_mounts == {"base_laser_link": "base_link"} and "mounted at the base (assumed)" in c.summary
    assert any("identity" in n and "calibration/ai_worker.yaml" in n for n in c.notes)
    aug = c.calibration(calib)
    assert np.allclose(aug.T("base_link", "base_laser_link"), np.eye(4)) and "base_laser_link" not in calib.frames
    # a frame the calibration has is mounted from it, without a note
    s2 = _sensors(lasers=[_laser("/scan_l", "lidar_l_link")])
    c2 = choose_sensors(s2, _cfg(), calibration=calib)
    assert not c2.assumed_mounts and "via the calibration" in c2.summary


def test_all_inf_scans_are_a_note_not_a_crash():
    dead, alive = _laser("/scan_a", "la", valid=0), _laser("/scan_b", "lb")
    s = _sensors(lasers=[dead, alive], static={"la": ("base_link", _T(0.2)), "lb": ("base_link", _T(-0.2))})
    c = choose_sensors(s, _cfg())
    assert c.topics == ["/scan_b"] and any("/scan_a hold no finite return" in n and "not used" in n for n in c.notes)
    only = _sensors(lasers=[dead], static={"la": ("base_link", _T(0.2))})
    c2 = choose_sensors(only, _cfg())
    assert c2.topics == ["/scan_a"] and any("hold no finite return" in n for n in c2.notes)


def test_explicit_paths_follow_the_fields_set_from_the_root():
    assert explicit_paths(_cfg()) == set()
    intel = explicit_paths(_cfg(REPO / "configs" / "mapping_intel.yaml"))
    assert {"mapping.odom.scan2d.topics", "robot.camera", "mapping.pose_graph.noise.wheel_xy_per_m"} <= intel
    # defaults built with arguments in code (the 3D lidar's own KISS-ICP block) are not user values
    assert not any(p.startswith("mapping.sensors") for p in intel)


# ----------------------------------------------------------------------------------- mapg map, no -c
_ROOM = [((0, -3), (10, -3)), ((10, -3), (10, 3)), ((10, 3), (0, 3)), ((0, 3), (0, -3)),  # 10 x 6 m
         ((3, 1.2), (3.6, 1.2)), ((3.6, 1.2), (3.6, 1.8)), ((3.6, 1.8), (3, 1.8)), ((3, 1.8), (3, 1.2)),  # a pillar
         ((6, -2.0), (6.8, -1.4)), ((6.8, -1.4), (7.4, -2.2)),  # a cabinet corner
         ((2, -3), (2, -2.2)), ((8.5, 3), (8.5, 2.0))]  # wall stubs


def _ranges(x, y, yaw, n, fov, r_max):
    """Ray-cast a planar scan of the room from (x, y, yaw)."""
    a = yaw - fov / 2 + fov / n * np.arange(n)
    d = np.stack([np.cos(a), np.sin(a)], axis=1)
    seg = np.asarray(_ROOM, dtype=float)
    p, q = seg[:, 0], seg[:, 1]
    e = q - p
    o = np.array([x, y])
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    w = p[None] - o
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
        u = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1), t, np.inf)
    r = t.min(axis=1)
    return np.where(r <= r_max, r, np.inf)


def _write_base_scan_log(path, duration_s=6.0):
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.nav import odometry_msg, tf_message, transform_stamped_msg
    from mapg_robot.msgs.sensors import laserscan_msg

    n, fov, r_max, mount = 360, np.radians(270.0), 12.0, _T(0.2)
    with McapLogWriter(path) as w:
        w.write("/tf_static", TF, tf_message([transform_stamped_msg(mount, "base_link", "base_laser", T0_NS)]), T0_NS)
        for k in range(int(duration_s * 50) + 1):  # 50 Hz clock: odom every tick, a scan every 5th (10 Hz)
            t = k * 0.02
            ns = T0_NS + int(round(t * 1e9))
            x, y, yaw = 1.5 + 0.8 * t, 0.3 * np.sin(0.5 * t), 0.15 * np.cos(0.5 * t) - 0.15
            T = _T(x, y, yaw)
            w.write("/odom", ODOM, odometry_msg(T, np.array([0.8, 0.0, 0.0]), ns), ns)
            if k % 5 == 0:
                L = T @ mount
                r = _ranges(L[0, 3], L[1, 3], np.arctan2(L[1, 0], L[0, 0]), n, fov, r_max)
                w.write("/base_scan", LASER, laserscan_msg(r, ns, "base_laser", -fov / 2, fov / n, 0.1, r_max), ns)


def test_mapg_map_without_config_maps_a_single_base_scan_log(tmp_path):
    log, out = tmp_path / "room.mcap", tmp_path / "maps" / "room"
    _write_base_scan_log(log)
    p = subprocess.run([*MAPG, "map", str(log), "--out", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    line = ("auto: scan2d on /base_scan (360 beams, 270°, 10.0 Hz, frame base_laser via /tf_static), wheel odometry "
            "/odom; configured /scan_left, /scan_right are not in the log")
    assert line in p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["keyframes"] > 3 and summary["frontend"] == "scan2d"
    auto = summary["autoconfig"]
    assert auto["enabled"] and not auto["kept_config"] and auto["topics"] == ["/base_scan"] and auto["summary"] == line
    assert auto["overrides"]["mapping"]["odom"]["kiss"]["max_range"] == pytest.approx(0.99 * 12 - 0.2)
    import yaml

    resolved = yaml.safe_load((out / "config.resolved.yaml").read_text())
    assert resolved["mapping"]["odom"]["scan2d"]["topics"] == ["/base_scan"]
    # the map: the room's walls 10 x 6 m, within a few cells
    from mapg_robot.mapping.occupancy import load_map

    view = load_map(out / "map.yaml")
    occ = np.argwhere(view.grid == 100)
    assert len(occ) > 200
    span = (occ.max(axis=0) - occ.min(axis=0)) * view.resolution
    assert sorted(span) == pytest.approx([6.0, 10.0], abs=0.3)
    # --no-auto keeps the old behaviour (the AI Worker's topics are not in the log)
    p2 = subprocess.run([*MAPG, "map", str(log), "--out", str(tmp_path / "m2"), "--no-auto"], capture_output=True,
                        text=True, cwd=REPO, timeout=300)
    assert p2.returncode == 1 and "no keyframes" in p2.stderr and "auto:" not in p2.stderr


def test_mapg_map_of_odometry_and_imu_only_is_one_sentence(tmp_path):
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.geometry import header
    from mapg_robot.msgs.nav import odometry_msg
    from mapg_robot.msgs.typestore import msg_class

    log = tmp_path / "imu.mcap"
    V, Q = msg_class("geometry_msgs/msg/Vector3"), msg_class("geometry_msgs/msg/Quaternion")
    with McapLogWriter(log) as w:
        for k in range(20):
            ns = T0_NS + k * 50_000_000
            w.write("/odom", ODOM, odometry_msg(_T(0.01 * k), np.array([0.2, 0.0, 0.0]), ns), ns)
            imu = msg_class("sensor_msgs/msg/Imu")(
                header=header(ns, "imu_link"), orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=np.zeros(9), angular_velocity=V(x=0.0, y=0.0, z=0.0),
                angular_velocity_covariance=np.zeros(9), linear_acceleration=V(x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=np.zeros(9))
            w.write("/imu", "sensor_msgs/msg/Imu", imu, ns)
    p = subprocess.run([*MAPG, "map", str(log), "--out", str(tmp_path / "m")], capture_output=True, text=True, cwd=REPO,
                       timeout=120)
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert "topics: /odom (Odometry), /imu (Imu): no range sensor" in p.stderr
    assert not (tmp_path / "m").exists()


# ----------------------------------------------------------------------------------- the live node
def test_live_node_chooses_from_the_bus(loopback_endpoint):
    """A robot with one /base_scan, /odom and a /tf_static sent once: the node maps /base_scan, and the
    mount heard while choosing is kept (this bus has no transient-local cache)."""
    import threading

    from mapg_robot.bus.session import Bus
    from mapg_robot.msgs.nav import odometry_msg, tf_message, transform_stamped_msg
    from mapg_robot.msgs.sensors import laserscan_msg
    from mapg_robot.nodes.mapping_node import MappingNode
    from tests.conftest import loopback_bus_config

    robot = Bus(loopback_bus_config(loopback_endpoint, "robot", listen=True, domain_id=31))
    scan_pub, odom_pub = robot.publisher("/base_scan", LASER), robot.publisher("/odom", ODOM)
    tf_pub = robot.publisher("/tf_static", TF)
    stop = threading.Event()

    def drive():
        fov, n, k = np.radians(270.0), 360, 0
        while not stop.is_set():
            ns = T0_NS + k * 100_000_000
            T = _T(1.5 + 0.05 * k)
            if k < 40:  # /tf_static only during the first seconds, like a latched message nobody repeats
                tf_pub.publish(tf_message([transform_stamped_msg(_T(0.2), "base_link", "base_laser", ns)]))
            odom_pub.publish(odometry_msg(T, np.array([0.5, 0.0, 0.0]), ns))
            r = _ranges(T[0, 3] + 0.2, T[1, 3], 0.0, n, fov, 12.0)
            scan_pub.publish(laserscan_msg(r, ns, "base_laser", -fov / 2, fov / n, 0.1, 12.0))
            k += 1
            stop.wait(0.1)

    th = threading.Thread(target=drive, daemon=True)
    th.start()
    cfg = _cfg()
    cfg.bus = loopback_bus_config(loopback_endpoint, "mapping", listen=False, domain_id=31)
    node = None
    try:
        node = MappingNode(cfg, auto_wait_s=3.0)
        choice = node.autoconfig
        assert choice is not None and not choice.kept and choice.topics == ["/base_scan"], choice
        assert choice.summary.startswith("auto: scan2d on /base_scan (360 beams, 270°, 10.0 Hz, frame base_laser via "
                                         "/tf_static), wheel odometry /odom")
        assert "/base_scan" in node.inputs and "/scan_left" not in node.inputs
        assert node.cfg.mapping.odom.scan2d.topics == ["/base_scan"]
        assert np.allclose(node.mapper.static_tf.T_base("base_laser"), _T(0.2))  # from the heard /tf_static
    finally:
        stop.set()
        th.join(2.0)
        if node is not None:
            node.close()
        robot.close()


def test_live_node_with_nothing_on_the_bus_keeps_its_config(loopback_endpoint):
    from mapg_robot.nodes.mapping_node import MappingNode
    from tests.conftest import loopback_bus_config

    cfg = _cfg()
    cfg.bus = loopback_bus_config(loopback_endpoint, "mapping", listen=True, domain_id=32)
    cfg.mapping_node.auto_wait_s = 0.5  # the config's wait (mapping_node.auto_wait_s), no argument
    node = MappingNode(cfg)
    try:
        assert node.autoconfig is None and set(node.inputs) >= {"/scan_left", "/scan_right"}
    finally:
        node.close()
