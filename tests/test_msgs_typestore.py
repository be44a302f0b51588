"""Typestore, CDR bytes, RIHS01 hashes, MCAP schema text and pose/matrix geometry.

Expected CDR bytes are built independently with `struct`, so these tests pin the
wire format rather than just round-tripping through the code under test.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mapg_robot.errors import MapgError, MessageTypeError
from mapg_robot.msgs import deserialize, msg_class, msgdef, normalize_type, rihs01, serialize
from mapg_robot.msgs.geometry import (
    header,
    matrix_from_xyz_quat,
    ns_from_stamp,
    pose_msg,
    pose_to_matrix,
    se2_matrix,
    stamp_from_ns,
    transform_msg,
    transform_to_matrix,
    yaw_of,
)
from mapg_robot.msgs.nav import string_msg, twist_msg, twist_to_array

CDR_LE = b"\x00\x01\x00\x00"  # encapsulation header: CDR, little-endian

VISION_TYPES = [
    "vision_msgs/msg/ObjectHypothesis",
    "vision_msgs/msg/ObjectHypothesisWithPose",
    "vision_msgs/msg/BoundingBox3D",
    "vision_msgs/msg/Detection3D",
    "vision_msgs/msg/Detection3DArray",
]


# --------------------------------------------------------------------------- CDR bytes


def test_twist_cdr_exact_bytes():
    data = serialize(twist_msg(0.5, -0.25, 1.5), "geometry_msgs/msg/Twist")
    assert len(data) == 52
    assert data[:4] == CDR_LE
    # linear (0.5, -0.25, 0), angular (0, 0, 1.5): six float64 LE right after the header
    assert data == CDR_LE + struct.pack("<6d", 0.5, -0.25, 0.0, 0.0, 0.0, 1.5)
    assert struct.unpack_from("<d", data, 4)[0] == 0.5  # linear.x
    assert struct.unpack_from("<d", data, 12)[0] == -0.25  # linear.y
    assert struct.unpack_from("<d", data, 44)[0] == 1.5  # angular.z


def test_twist_decode_from_handmade_bytes():
    raw = CDR_LE + struct.pack("<6d", 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    msg = deserialize(raw, "geometry_msgs/Twist")
    assert (msg.linear.x, msg.linear.y, msg.linear.z) == (1.0, 2.0, 3.0)
    assert (msg.angular.x, msg.angular.y, msg.angular.z) == (4.0, 5.0, 6.0)
    np.testing.assert_array_equal(twist_to_array(msg), [1.0, 2.0, 6.0])
    assert deserialize(memoryview(raw), "geometry_msgs/msg/Twist").angular.z == 6.0


def test_string_cdr_exact_bytes():
    data = serialize(string_msg("hi"), "std_msgs/msg/String")
    assert data == CDR_LE + struct.pack("<I", 3) + b"hi\x00"
    assert data.hex() == "0001000003000000686900"
    assert deserialize(data, "std_msgs/String").data == "hi"


def test_string_cdr_utf8_length_counts_bytes():
    data = serialize(string_msg("é"), "std_msgs/msg/String")  # 2 UTF-8 bytes + NUL
    assert data == CDR_LE + struct.pack("<I", 3) + "é".encode() + b"\x00"


def test_header_cdr_layout():
    hdr = header(1_700_000_000_123_456_789, "map")
    data = serialize(hdr, "std_msgs/msg/Header")
    expected = CDR_LE + struct.pack("<iI", 1_700_000_000, 123_456_789) + struct.pack("<I", 4) + b"map\x00"
    assert data == expected


# --------------------------------------------------------------------------- hashes, types


def test_rihs01_std_string_known_value():
    assert rihs01("std_msgs/msg/String") == (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    assert rihs01("std_msgs/String") == rihs01("std_msgs::msg::String")


@pytest.mark.parametrize("msgtype", VISION_TYPES + ["sensor_msgs/msg/PointCloud2", "tf2_msgs/msg/TFMessage"])
def test_rihs01_format(msgtype):
    h = rihs01(msgtype)
    assert h.startswith("RIHS01_") and len(h) == 7 + 64
    int(h[7:], 16)


def test_rihs01_differs_between_types():
    hashes = {rihs01(t) for t in VISION_TYPES}
    assert len(hashes) == len(VISION_TYPES)


@pytest.mark.parametrize(
    "given, full",
    [
        ("std_msgs/String", "std_msgs/msg/String"),
        ("std_msgs/msg/String", "std_msgs/msg/String"),
        ("std_msgs::msg::String", "std_msgs/msg/String"),
        ("/vision_msgs/Detection3D", "vision_msgs/msg/Detection3D"),
    ],
)
def test_normalize_type(given, full):
    assert normalize_type(given) == full


@pytest.mark.parametrize("msgtype", VISION_TYPES)
def test_vision_msgs_registered(msgtype):
    cls = msg_class(msgtype)
    assert cls.__msgtype__ == msgtype


def test_object_hypothesis_cdr_layout():
    H = msg_class("vision_msgs/msg/ObjectHypothesis")
    data = serialize(H(class_id="cup", score=0.75), "vision_msgs/msg/ObjectHypothesis")
    # string (len 4 incl. NUL) ends at offset 8 of the payload -> float64 already 8-aligned
    assert data == CDR_LE + struct.pack("<I", 4) + b"cup\x00" + struct.pack("<d", 0.75)
    H2 = msg_class("vision_msgs/msg/ObjectHypothesis")
    data2 = serialize(H2(class_id="a", score=1.0), "vision_msgs/msg/ObjectHypothesis")
    # "a\0" ends at payload offset 6 -> 2 padding bytes before the float64
    assert data2 == CDR_LE + struct.pack("<I", 2) + b"a\x00" + b"\x00\x00" + struct.pack("<d", 1.0)


@pytest.mark.parametrize(
    "call",
    [
        lambda t: msg_class(t),
        lambda t: rihs01(t),
        lambda t: msgdef(t),
        lambda t: deserialize(CDR_LE + b"\x00" * 8, t),
        lambda t: serialize(string_msg("x"), t),
    ],
    ids=["msg_class", "rihs01", "msgdef", "deserialize", "serialize"],
)
def test_unknown_type_raises_message_type_error(call):
    with pytest.raises(MessageTypeError, match="no_such_msgs/msg/Thing"):
        call("no_such_msgs/msg/Thing")
    assert issubclass(MessageTypeError, MapgError)


# --------------------------------------------------------------------------- MCAP schema text


def test_msgdef_detection3darray_sections():
    text = msgdef("vision_msgs/msg/Detection3DArray")
    first = text.split("\n=", 1)[0]
    assert first.splitlines() == ["std_msgs/Header header", "vision_msgs/Detection3D[] detections"]
    sep = "=" * 80
    for dep in ["std_msgs/Header", "builtin_interfaces/Time", "vision_msgs/Detection3D",
                "vision_msgs/ObjectHypothesisWithPose", "vision_msgs/ObjectHypothesis",
                "vision_msgs/BoundingBox3D", "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose",
                "geometry_msgs/Vector3"]:
        assert f"{sep}\nMSG: {dep}\n" in text, dep
    assert text.count("MSG: vision_msgs/Detection3D\n") == 1  # each dependency listed once
    assert "float64[36] covariance" in text


def test_msgdef_parses_back_with_same_hash():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    name = "vision_msgs/msg/Detection3DArray"
    types = get_types_from_msg(msgdef(name), name)
    assert set(VISION_TYPES) <= set(types)
    _, fields = types["vision_msgs/msg/Detection3D"]
    assert [f[0] for f in fields] == ["header", "results", "bbox", "id"]
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    assert store.hash_rihs01(name) == rihs01(name)


def test_msgdef_string():
    assert msgdef("std_msgs/String").strip() == "string data"


# --------------------------------------------------------------------------- stamps


@pytest.mark.parametrize(
    "t_ns, sec, nanosec",
    [(0, 0, 0), (1_500_000_001, 1, 500_000_001), (1_700_000_000_999_999_999, 1_700_000_000, 999_999_999),
     (-1, -1, 999_999_999)],
)
def test_stamp_from_ns(t_ns, sec, nanosec):
    st = stamp_from_ns(t_ns)
    assert (st.sec, st.nanosec) == (sec, nanosec)
    assert ns_from_stamp(st) == t_ns


# --------------------------------------------------------------------------- pose / transform


def _random_T(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-10, 10, 3)
    return T


@pytest.mark.parametrize("seed", range(5))
def test_pose_matrix_round_trip_random(seed):
    rng = np.random.default_rng(seed)
    T = _random_T(rng)
    pose = pose_msg(T)
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(pose_to_matrix(pose), T, atol=1e-12)
    back = deserialize(serialize(pose, "geometry_msgs/msg/Pose"), "geometry_msgs/msg/Pose")
    np.testing.assert_allclose(pose_to_matrix(back), T, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_transform_matrix_round_trip_random(seed):
    rng = np.random.default_rng(100 + seed)
    T = _random_T(rng)
    tf = deserialize(serialize(transform_msg(T), "geometry_msgs/msg/Transform"), "geometry_msgs/msg/Transform")
    np.testing.assert_allclose(transform_to_matrix(tf), T, atol=1e-12)


def test_pose_msg_known_quaternion():
    # 90 deg about z: q = (0, 0, sin45, cos45)
    pose = pose_msg(se2_matrix(1.0, 2.0, np.pi / 2, z=3.0))
    assert (pose.position.x, pose.position.y, pose.position.z) == (1.0, 2.0, 3.0)
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    q *= np.sign(q[3])
    np.testing.assert_allclose(q, [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)


def test_matrix_from_xyz_quat_known_and_unnormalised():
    T = matrix_from_xyz_quat((1, 2, 3), (0, 0, 2.0, 0))  # 180 deg about z, scaled by 2
    np.testing.assert_allclose(T[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    np.testing.assert_array_equal(T[:3, 3], [1, 2, 3])
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


@pytest.mark.parametrize("q", [(0, 0, 0, 0), (np.nan, 0, 0, 1), (0, np.inf, 0, 1)])
def test_bad_quaternion_raises(q):
    with pytest.raises(MapgError, match="quaternion"):
        matrix_from_xyz_quat((0, 0, 0), q)
    with pytest.raises(ValueError):  # still a ValueError for callers that catch that
        matrix_from_xyz_quat((0, 0, 0), q)


def test_zero_quaternion_from_message_raises():
    Pose = msg_class("geometry_msgs/msg/Pose")
    pose = Pose(position=msg_class("geometry_msgs/msg/Point")(x=0.0, y=0.0, z=0.0),
                orientation=msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=0.0))
    with pytest.raises(MapgError):
        pose_to_matrix(pose)


@pytest.mark.parametrize("yaw", [0.0, 0.3, np.pi / 2, 3.0, -2.5, -np.pi / 2])
def test_se2_matrix_and_yaw_of(yaw):
    T = se2_matrix(1.5, -2.0, yaw, z=0.25)
    np.testing.assert_allclose(T[:2, :2], [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    np.testing.assert_array_equal(T[:3, 3], [1.5, -2.0, 0.25])
    np.testing.assert_array_equal(T[2, :3], [0, 0, 1])
    assert yaw_of(T) == pytest.approx(yaw, abs=1e-12)
    # se2 point mapping: base x axis points along yaw
    np.testing.assert_allclose(T @ [1, 0, 0, 1], [1.5 + np.cos(yaw), -2.0 + np.sin(yaw), 0.25, 1])


def test_yaw_of_wraps_to_pi():
    assert yaw_of(se2_matrix(0, 0, 2 * np.pi + 0.1)) == pytest.approx(0.1)
    assert yaw_of(se2_matrix(0, 0, np.pi)) == pytest.approx(np.pi)
