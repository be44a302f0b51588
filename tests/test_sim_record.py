"""simulate(): deterministic MCAP + ground-truth sidecar, message contents and timing."""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.config.robot import RobotConfig
from mapg_robot.config.sim import SimConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.detections import detection3d_array_to_list
from mapg_robot.msgs.geometry import ns_from_stamp
from mapg_robot.msgs.sensors import depth_to_metres, image_to_numpy, pointcloud2_to_numpy
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.sim.catalog import CATALOG
from mapg_robot.sim.gt import GT_KEYS
from mapg_robot.sim.occupancy import read_pgm
from mapg_robot.sim.record import simulate

SHORT = 3.0


def _messages(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            yield channel.topic, schema.name, msg


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    out = {}
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        d = tmp_path_factory.mktemp(name)
        out[name] = simulate(SimConfig(seed=seed, duration_s=SHORT), RobotConfig(), d / "log.mcap")
    return out


def test_same_seed_same_bytes_other_seed_differs(short_runs):
    a, b, c = short_runs["a"], short_runs["b"], short_runs["c"]
    assert a.mcap_path.read_bytes() == b.mcap_path.read_bytes()
    assert a.gt_path.read_bytes() == b.gt_path.read_bytes()
    assert a.pgm_path.read_bytes() == b.pgm_path.read_bytes()
    assert a.mcap_path.read_bytes() != c.mcap_path.read_bytes()
    assert a.gt_path.read_bytes() != c.gt_path.read_bytes()


def test_ground_truth_sidecar_schema(short_runs):
    res = short_runs["a"]
    assert res.gt_path.name == "log.gt.json"
    doc = json.loads(res.gt_path.read_text())
    assert tuple(doc) == GT_KEYS
    assert doc["schema"] == "mapg-sim-gt/1" and doc["seed"] == 7 and doc["floor_z"] == 0.0
    assert len(doc["rooms"]) >= 5
    for r in doc["rooms"]:
        assert set(r) == {"id", "label", "polygon"} and len(r["polygon"]) >= 3
    assert len(doc["objects"]) >= 25 and len(CATALOG) >= 30
    room_ids = {r["id"] for r in doc["rooms"]}
    for o in doc["objects"]:
        assert set(o) == {"id", "label", "synonyms", "attributes", "center", "size", "yaw", "has_front", "room"}
        assert set(o["attributes"]) == {"color"} and o["room"] in room_ids
        assert len(o["center"]) == 3 and len(o["size"]) == 3 and isinstance(o["has_front"], bool)
    labels = [o["label"] for o in doc["objects"]]
    assert max(labels.count(l) for l in set(labels)) >= 2  # duplicated categories
    traj = np.array(doc["trajectory"])
    assert traj.shape[1] == 8 and np.all(np.diff(traj[:, 0]) > 0)
    assert 1.0 / np.diff(traj[:, 0]).max() >= 20.0 - 1e-6
    assert traj[0, 0] == pytest.approx(1_700_000_000.0) and traj[-1, 0] - traj[0, 0] == pytest.approx(SHORT)
    np.testing.assert_allclose(np.linalg.norm(traj[:, 4:], axis=1), 1.0, atol=1e-5)
    occ = doc["occupancy"]
    assert occ["resolution"] == 0.05 and len(occ["origin"]) == 2
    pgm = res.gt_path.parent / occ["pgm"]
    assert pgm.is_file() and not Path(occ["pgm"]).is_absolute()
    img = read_pgm(pgm.read_bytes())
    assert set(np.unique(img)) == {0, 205, 254}
    yaml_text = (res.gt_path.parent / "log.gt.yaml").read_text()
    assert "image: log.gt.pgm" in yaml_text and "mode: trinary" in yaml_text


def test_log_topics_stamps_and_contents(short_runs):
    res = short_runs["a"]
    t0 = 1_700_000_000 * 10 ** 9
    by_topic = defaultdict(list)
    for topic, msgtype, m in _messages(res.mcap_path):
        by_topic[topic].append((msgtype, m.log_time, m.data))
    expected = {"/scan_left", "/scan_right", "/odom", "/tf", "/tf_static", "/clock", "/detections",
                "/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered",
                "/zed/zed_node/rgb/camera_info"}
    assert set(by_topic) == expected and "/points" not in by_topic
    assert {t: len(v) for t, v in by_topic.items()} == res.topic_counts
    for topic, items in by_topic.items():
        logs = [lt for _, lt, _ in items]
        assert logs == sorted(logs), topic
        stamps = []
        for msgtype, lt, data in items:
            msg = deserialize(data, msgtype)
            hdr = msg.transforms[0].header if msgtype.endswith("TFMessage") else (
                None if msgtype.endswith("Clock") else msg.header)
            st = ns_from_stamp(msg.clock) if hdr is None else ns_from_stamp(hdr.stamp)
            assert t0 <= st <= lt <= st + 100_000_000, topic
            stamps.append(st)
        assert stamps == sorted(stamps), topic
    n_scan = len(by_topic["/scan_left"])
    assert 9 * SHORT <= n_scan <= 11 * SHORT + 1 and 20 * SHORT <= len(by_topic["/odom"]) <= 50 * SHORT + 1
    scan = deserialize(by_topic["/scan_left"][0][2], "sensor_msgs/msg/LaserScan")
    assert scan.header.frame_id == "lidar_l_link" and len(scan.ranges) == 540 and scan.time_increment > 0
    assert np.isinf(scan.ranges).any() and np.isfinite(scan.ranges).sum() > 100
    odom = deserialize(by_topic["/odom"][-1][2], "nav_msgs/msg/Odometry")
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    tf_static = deserialize(by_topic["/tf_static"][0][2], "tf2_msgs/msg/TFMessage")
    assert {t.child_frame_id for t in tf_static.transforms} >= {"lidar_l_link", "lidar_r_link", "zed_left_camera_optical_frame"}
    rgb = image_to_numpy(deserialize(by_topic["/zed/zed_node/rgb/image_rect_color"][0][2], "sensor_msgs/msg/Image"))
    depth_msg = deserialize(by_topic["/zed/zed_node/depth/depth_registered"][0][2], "sensor_msgs/msg/Image")
    assert depth_msg.encoding == "16UC1" and rgb.shape == (90, 160, 3)
    depth = depth_to_metres(depth_msg)
    assert np.nanmin(depth) > 0.1 and np.nanmax(depth) < 15.0
    frame_ids = set()
    for _, _, data in by_topic["/detections"]:
        _, fid, dets = detection3d_array_to_list(deserialize(data, "vision_msgs/msg/Detection3DArray"))
        frame_ids.add(fid)
    assert frame_ids == {"zed_left_camera_optical_frame"}


def test_full_profile_has_a_3d_lidar_with_point_times(tmp_path):
    res = simulate(SimConfig(profile="full", duration_s=0.35, sensors={"camera_width": 64, "camera_height": 36}),
                   RobotConfig(), tmp_path / "full.mcap")
    clouds = [(m.log_time, m.data) for topic, _, m in _messages(res.mcap_path) if topic == "/points"]
    assert len(clouds) >= 2
    msg = deserialize(clouds[0][1], "sensor_msgs/msg/PointCloud2")
    assert [f.name for f in msg.fields] == ["x", "y", "z", "intensity", "time"] and msg.header.frame_id == "lidar_3d_link"
    pc = pointcloud2_to_numpy(msg)
    assert len(pc["xyz"]) > 5000 and 0.0 <= pc["time_s"].min() and pc["time_s"].max() < 0.1
    # published when the sweep is complete
    assert clouds[0][0] >= ns_from_stamp(msg.header.stamp) + 100_000_000


def test_bad_output_path_is_one_clear_error(tmp_path):
    with pytest.raises(MapgError, match="must end in .mcap"):
        simulate(SimConfig(duration_s=1.0), RobotConfig(), tmp_path / "log.bag")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(MapgError, match="cannot create the output directory"):
        simulate(SimConfig(duration_s=1.0), RobotConfig(), blocker / "sub" / "log.mcap")


def test_profiles_resolve_sensor_settings():
    robot = RobotConfig()
    d = SimConfig().sensor_settings(robot)
    assert (d.camera_width, d.camera_height, d.camera_rate_hz, d.lidar_3d) == (160, 90, 2.0, False)
    assert 20 <= d.odom_rate_hz <= 50 and d.scan_rate_hz == 10.0
    f = SimConfig(profile="full", sensors={"camera_rate_hz": 5.0}).sensor_settings(robot)
    assert (f.camera_width, f.camera_height, f.lidar_3d, f.camera_rate_hz) == (640, 360, True, 5.0)
    run = SimConfig(profile="full").robot_for_run(robot)
    assert run.lidar_3d is not None and run.lidar_3d.rings == 16 and run.camera.width == 640
    with pytest.raises(ValueError):
        SimConfig(profile="fast")
