"""nav/geometry/tf2/std converters and vision_msgs detections: CDR round trips with known values."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.errors import MapgError
from mapg_robot.msgs import deserialize, serialize
from mapg_robot.msgs.detections import Detection, detection3d_array_msg, detection3d_array_to_list
from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, se2_matrix, transform_to_matrix, yaw_of
from mapg_robot.msgs.nav import (
    occupancy_grid_msg,
    occupancy_grid_to_numpy,
    odometry_msg,
    odometry_to_matrix,
    path_msg,
    path_to_matrices,
    pose_stamped_msg,
    string_msg,
    tf_message,
    transform_stamped_msg,
    twist_msg,
    twist_to_array,
)

T_NS = 1_700_000_123_000_000_042


def cdr(msg, msgtype):
    return deserialize(serialize(msg, msgtype), msgtype)


def T_xyz_rpy(xyz, rpy):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


# --------------------------------------------------------------------------- Twist, String, PoseStamped


def test_twist_round_trip():
    msg = cdr(twist_msg(0.4, -0.1, 0.7), "geometry_msgs/msg/Twist")
    assert (msg.linear.z, msg.angular.x, msg.angular.y) == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(twist_to_array(msg), [0.4, -0.1, 0.7])


def test_string_round_trip():
    assert cdr(string_msg("go to the kitchen"), "std_msgs/msg/String").data == "go to the kitchen"
    assert cdr(string_msg(""), "std_msgs/msg/String").data == ""


def test_pose_stamped_round_trip():
    T = T_xyz_rpy([1, 2, 3], [0.1, -0.2, 0.3])
    msg = cdr(pose_stamped_msg(T, T_NS, "map"), "geometry_msgs/msg/PoseStamped")
    assert msg.header.frame_id == "map" and ns_from_stamp(msg.header.stamp) == T_NS
    np.testing.assert_allclose(pose_to_matrix(msg.pose), T, atol=1e-12)


def test_transform_stamped_round_trip_and_layout():
    T = se2_matrix(1.0, 2.0, 0.0)
    raw = serialize(transform_stamped_msg(T, "odom", "base_link", 5_000_000_007), "geometry_msgs/msg/TransformStamped")
    # payload: stamp @0, "odom\0" @12..17, pad 3, "base_link\0" @24..34, pad 6 to 8-align, 7 float64 @40
    expected = (b"\x00\x01\x00\x00" + struct.pack("<iI", 5, 7) + struct.pack("<I", 5) + b"odom\x00"
                + b"\x00\x00\x00" + struct.pack("<I", 10) + b"base_link\x00" + b"\x00" * 6
                + struct.pack("<7d", 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    assert raw == expected
    msg = deserialize(raw, "geometry_msgs/msg/TransformStamped")
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    np.testing.assert_allclose(transform_to_matrix(msg.transform), T, atol=1e-12)


# --------------------------------------------------------------------------- TFMessage


def test_tf_message_two_transforms():
    T1 = T_xyz_rpy([0.1, 0.0, 0.3], [0, 0, 0.5])
    T2 = T_xyz_rpy([-1.0, 2.0, 0.0], [0.3, 0.2, -1.0])
    msg = cdr(tf_message([transform_stamped_msg(T1, "odom", "base_link", T_NS),
                          transform_stamped_msg(T2, "base_link", "camera_link", T_NS + 1)]),
              "tf2_msgs/msg/TFMessage")
    assert len(msg.transforms) == 2
    a, b = msg.transforms
    assert (a.header.frame_id, a.child_frame_id) == ("odom", "base_link")
    assert (b.header.frame_id, b.child_frame_id) == ("base_link", "camera_link")
    assert ns_from_stamp(a.header.stamp) == T_NS and ns_from_stamp(b.header.stamp) == T_NS + 1
    np.testing.assert_allclose(transform_to_matrix(a.transform), T1, atol=1e-12)
    np.testing.assert_allclose(transform_to_matrix(b.transform), T2, atol=1e-12)
    # chaining them gives odom -> camera
    np.testing.assert_allclose(transform_to_matrix(a.transform) @ transform_to_matrix(b.transform), T1 @ T2,
                               atol=1e-12)


def test_tf_message_empty():
    assert cdr(tf_message([]), "tf2_msgs/msg/TFMessage").transforms == []


# --------------------------------------------------------------------------- Odometry, Path


def test_odometry_round_trip():
    T = se2_matrix(3.0, -1.5, 2.0)
    msg = cdr(odometry_msg(T, np.array([0.5, 0.1, -0.3]), T_NS), "nav_msgs/msg/Odometry")
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    assert ns_from_stamp(msg.header.stamp) == T_NS
    np.testing.assert_allclose(odometry_to_matrix(msg), T, atol=1e-12)
    assert yaw_of(odometry_to_matrix(msg)) == pytest.approx(2.0)
    tw = msg.twist.twist
    assert (tw.linear.x, tw.linear.y, tw.linear.z) == (0.5, 0.1, 0.0)
    assert (tw.angular.x, tw.angular.y, tw.angular.z) == (0.0, 0.0, -0.3)
    P = np.asarray(msg.pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(np.diag(P), [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3])
    np.testing.assert_array_equal(P - np.diag(np.diag(P)), 0)
    np.testing.assert_array_equal(np.diag(np.asarray(msg.twist.covariance).reshape(6, 6)),
                                  [1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3])


def test_odometry_custom_frames_and_covariance():
    msg = cdr(odometry_msg(np.eye(4), [0, 0, 0], 0, frame_id="map", child_frame_id="robot",
                           pose_cov_diag=(1, 2, 3, 4, 5, 6), twist_cov_diag=(6, 5, 4, 3, 2, 1)),
              "nav_msgs/msg/Odometry")
    assert (msg.header.frame_id, msg.child_frame_id) == ("map", "robot")
    np.testing.assert_array_equal(np.asarray(msg.pose.covariance)[::7], [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(np.asarray(msg.twist.covariance)[::7], [6, 5, 4, 3, 2, 1])


@pytest.mark.parametrize(
    "kwargs",
    [dict(velocity_base=[1.0, 2.0]), dict(pose_cov_diag=(1.0,) * 5), dict(twist_cov_diag=(1.0,) * 36)],
    ids=["velocity-2", "pose-cov-5", "twist-cov-36"],
)
def test_odometry_bad_inputs_raise(kwargs):
    args = dict(T_odom_base=np.eye(4), velocity_base=[0.0, 0.0, 0.0], t_ns=0) | kwargs
    with pytest.raises(MapgError):
        odometry_msg(**args)


def test_path_round_trip():
    Ts = [se2_matrix(0.5 * i, 0.1 * i * i, 0.2 * i) for i in range(4)]
    msg = cdr(path_msg(Ts, T_NS, "map"), "nav_msgs/msg/Path")
    assert msg.header.frame_id == "map" and len(msg.poses) == 4
    assert all(p.header.frame_id == "map" and ns_from_stamp(p.header.stamp) == T_NS for p in msg.poses)
    out = path_to_matrices(msg)
    for T, U in zip(Ts, out):
        np.testing.assert_allclose(U, T, atol=1e-12)
    assert [yaw_of(U) for U in out] == pytest.approx([0.0, 0.2, 0.4, 0.6])
    assert path_to_matrices(cdr(path_msg([], 0), "nav_msgs/msg/Path")) == []


# --------------------------------------------------------------------------- OccupancyGrid


def test_occupancy_grid_round_trip_row0_is_lowest_y():
    grid = np.array([[-1, 0, 100, 0],
                     [0, 0, 0, 50],
                     [100, -1, 0, 0]], dtype=np.int8)
    msg = cdr(occupancy_grid_msg(grid, 0.05, (-2.0, 3.5), T_NS, origin_yaw=0.25), "nav_msgs/msg/OccupancyGrid")
    info = msg.info
    assert (info.width, info.height) == (4, 3)
    assert info.resolution == pytest.approx(0.05)
    assert (info.origin.position.x, info.origin.position.y) == (-2.0, 3.5)
    assert yaw_of(pose_to_matrix(info.origin)) == pytest.approx(0.25)
    assert ns_from_stamp(info.map_load_time) == T_NS and msg.header.frame_id == "map"
    # row-major, starting at the origin cell (0, 0): first row is the lowest-y row
    np.testing.assert_array_equal(msg.data, [-1, 0, 100, 0, 0, 0, 0, 50, 100, -1, 0, 0])
    g, res, origin = occupancy_grid_to_numpy(msg)
    assert g.dtype == np.int8 and g.shape == (3, 4)
    np.testing.assert_array_equal(g, grid)
    assert res == pytest.approx(0.05) and origin == (-2.0, 3.5)


def test_occupancy_grid_cell_world_position():
    # one occupied cell at row 2, col 1 of a 4x3 grid, 0.5 m cells, origin (10, 20)
    grid = np.zeros((4, 3), dtype=np.int8)
    grid[2, 1] = 100
    g, res, (ox, oy) = occupancy_grid_to_numpy(cdr(occupancy_grid_msg(grid, 0.5, (10.0, 20.0), 0),
                                                   "nav_msgs/msg/OccupancyGrid"))
    r, c = np.argwhere(g == 100)[0]
    assert (ox + (c + 0.5) * res, oy + (r + 0.5) * res) == (10.75, 21.25)


def test_occupancy_grid_accepts_integral_non_int8_input():
    g, _, _ = occupancy_grid_to_numpy(occupancy_grid_msg(np.array([[100.0, -1.0], [0.0, 7.0]]), 1.0, (0, 0), 0))
    np.testing.assert_array_equal(g, [[100, -1], [0, 7]])


@pytest.mark.parametrize(
    "grid",
    [np.array([[0, -2]]), np.array([[101, 0]]), np.array([[255]], dtype=np.uint8), np.array([[127]]),
     np.array([[50.5]]), np.array([[np.nan]]), np.zeros((2, 2, 2)), np.zeros(4), np.array([["a"]]),
     np.array([[True]])],
    ids=["-2", "101", "uint8-255", "127", "fraction", "nan", "3d", "1d", "str", "bool"],
)
def test_occupancy_grid_invalid_raises(grid):
    with pytest.raises(MapgError):
        occupancy_grid_msg(grid, 0.05, (0.0, 0.0), 0)


def test_occupancy_grid_data_size_mismatch_raises():
    msg = occupancy_grid_msg(np.zeros((2, 3)), 0.1, (0, 0), 0)
    msg.data = msg.data[:-1]
    with pytest.raises(MapgError, match="width\\*height"):
        occupancy_grid_to_numpy(msg)


# --------------------------------------------------------------------------- Detection3DArray


def test_detection3d_array_round_trip():
    yaw = 0.6
    T_box = se2_matrix(2.0, -1.0, yaw, z=0.4)
    cov = np.diag([0.01, 0.02, 0.03, 0.1, 0.2, 0.3])
    dets = [
        # hypotheses given worst first: the decoder must sort best first
        Detection([("chair", 0.3), ("sofa", 0.6)], T_box, np.array([0.5, 0.6, 0.9]), id="trk-7", pose_cov=cov),
        Detection([("cup", 0.9)], T_xyz_rpy([0.1, 0.2, 0.8], [0.2, -0.1, 3.0]), np.array([0.08, 0.08, 0.1])),
    ]
    raw = serialize(detection3d_array_msg(dets, T_NS, "camera_link"), "vision_msgs/msg/Detection3DArray")
    msg = deserialize(raw, "vision_msgs/msg/Detection3DArray")
    assert all(d.header.frame_id == "camera_link" for d in msg.detections)
    stamp, frame, out = detection3d_array_to_list(msg)
    assert stamp == T_NS and frame == "camera_link" and len(out) == 2
    a, b = out
    assert a.hypotheses == [("sofa", 0.6), ("chair", 0.3)]
    assert a.label == "sofa" and a.id == "trk-7"
    np.testing.assert_allclose(a.T_frame_box, T_box, atol=1e-12)
    assert yaw_of(a.T_frame_box) == pytest.approx(yaw)
    np.testing.assert_array_equal(a.size_xyz, [0.5, 0.6, 0.9])
    np.testing.assert_array_equal(a.pose_cov, cov)
    assert b.hypotheses == [("cup", 0.9)] and b.id == ""
    np.testing.assert_allclose(b.T_frame_box, dets[1].T_frame_box, atol=1e-12)
    np.testing.assert_array_equal(b.size_xyz, [0.08, 0.08, 0.1])
    np.testing.assert_array_equal(b.pose_cov, np.zeros((6, 6)))


def test_detection3d_result_pose_equals_box_pose():
    T_box = se2_matrix(1.0, 1.0, -1.2)
    msg = detection3d_array_msg([Detection([("a", 0.5), ("b", 0.4)], T_box, np.ones(3))], 0, "map")
    d = cdr(msg, "vision_msgs/msg/Detection3DArray").detections[0]
    assert [r.hypothesis.class_id for r in d.results] == ["a", "b"]
    for r in d.results:
        np.testing.assert_allclose(pose_to_matrix(r.pose.pose), T_box, atol=1e-12)


def test_detection_box_corner_in_frame():
    # a 2x1x1 box rotated 90 deg: its +x front points along frame +y
    T_box = se2_matrix(5.0, 0.0, np.pi / 2)
    _, _, (d,) = detection3d_array_to_list(cdr(detection3d_array_msg([Detection([("bed", 1.0)], T_box,
                                                                                np.array([2.0, 1.0, 1.0]))], 0, "map"),
                                                   "vision_msgs/msg/Detection3DArray"))
    front = d.T_frame_box @ np.array([d.size_xyz[0] / 2, 0, 0, 1])
    np.testing.assert_allclose(front[:3], [5.0, 1.0, 0.0], atol=1e-12)


def test_detection_without_hypotheses():
    msg = cdr(detection3d_array_msg([Detection([], np.eye(4), np.ones(3), id="x")], 0, "map"),
              "vision_msgs/msg/Detection3DArray")
    _, _, (d,) = detection3d_array_to_list(msg)
    assert d.hypotheses == [] and d.label == "" and d.id == "x"
    np.testing.assert_array_equal(d.pose_cov, np.zeros((6, 6)))


def test_detection_integer_covariance_serialised_as_float():
    cov = np.eye(6, dtype=np.int64) * 2
    msg = cdr(detection3d_array_msg([Detection([("a", 1.0)], np.eye(4), np.ones(3), pose_cov=cov)], 0, "m"),
              "vision_msgs/msg/Detection3DArray")
    np.testing.assert_array_equal(detection3d_array_to_list(msg)[2][0].pose_cov, 2 * np.eye(6))


def test_detection_bad_covariance_shape_raises():
    with pytest.raises(MapgError, match="pose_cov"):
        detection3d_array_msg([Detection([("a", 1.0)], np.eye(4), np.ones(3), pose_cov=np.eye(3))], 0, "m")


def test_detection3d_array_empty():
    stamp, frame, dets = detection3d_array_to_list(cdr(detection3d_array_msg([], 42, "map"),
                                                       "vision_msgs/msg/Detection3DArray"))
    assert (stamp, frame, dets) == (42, "map", [])
