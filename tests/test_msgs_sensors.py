"""sensor_msgs converters: PointCloud2, LaserScan, Image, CameraInfo — round trips through CDR with known values."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.msgs import deserialize, msg_class, serialize
from mapg_robot.msgs.geometry import header
from mapg_robot.msgs.sensors import (
    camera_info_K,
    camera_info_msg,
    depth_to_metres,
    image_msg,
    image_to_numpy,
    laserscan_msg,
    laserscan_to_points,
    pointcloud2_from_numpy,
    pointcloud2_to_numpy,
)

T_NS = 1_700_000_000_250_000_000


def cdr(msg, msgtype):
    """Serialise and decode again, as a subscriber would see the message."""
    return deserialize(serialize(msg, msgtype), msgtype)


def cloud_msg(rec: np.ndarray, fields, width, height=1, row_step=None, data=None, stamp_ns=T_NS):
    """A hand-made PointCloud2 (as a third-party driver would publish) from a structured array."""
    PF = msg_class("sensor_msgs/msg/PointField")
    point_step = rec.dtype.itemsize
    raw = rec.tobytes() if data is None else data
    return msg_class("sensor_msgs/msg/PointCloud2")(
        header=header(stamp_ns, "lidar"), height=height, width=width,
        fields=[PF(name=n, offset=o, datatype=d, count=1) for n, o, d in fields],
        is_bigendian=False, point_step=point_step,
        row_step=row_step if row_step is not None else point_step * width,
        data=np.frombuffer(raw, dtype=np.uint8), is_dense=False,
    )


# --------------------------------------------------------------------------- PointCloud2


def test_pointcloud2_round_trip_xyz_intensity_time():
    xyz = np.array([[1.0, 2.0, 3.0], [-4.5, 0.25, 8.0], [0.0, -1.0, 0.5]])
    inten = np.array([10.0, 200.0, 0.5])
    t = np.array([0.0, 0.05, 0.099])
    msg = cdr(pointcloud2_from_numpy(xyz, T_NS, "lidar", intensity=inten, time_s=t), "sensor_msgs/msg/PointCloud2")
    assert [f.name for f in msg.fields] == ["x", "y", "z", "intensity", "time"]
    assert [f.offset for f in msg.fields] == [0, 4, 8, 12, 16]
    assert all(f.datatype == 7 and f.count == 1 for f in msg.fields)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 3, 20, 60)
    assert msg.is_dense and not msg.is_bigendian
    assert msg.header.frame_id == "lidar" and msg.header.stamp.nanosec == 250_000_000
    # first point's bytes, packed independently
    assert bytes(msg.data[:20]) == struct.pack("<5f", 1.0, 2.0, 3.0, 10.0, 0.0)
    out = pointcloud2_to_numpy(msg)
    assert out["xyz"].dtype == np.float64 and out["xyz"].shape == (3, 3)
    np.testing.assert_allclose(out["xyz"], xyz, rtol=1e-6)
    np.testing.assert_allclose(out["intensity"], inten, rtol=1e-6)
    np.testing.assert_allclose(out["time_s"], t, atol=1e-7)


def test_pointcloud2_xyz_only():
    msg = cdr(pointcloud2_from_numpy(np.array([[1, 2, 3]]), 0, "l"), "sensor_msgs/msg/PointCloud2")
    assert msg.point_step == 12 and len(msg.data) == 12
    out = pointcloud2_to_numpy(msg)
    assert set(out) == {"xyz"}
    np.testing.assert_array_equal(out["xyz"], [[1, 2, 3]])


def test_pointcloud2_empty():
    out = pointcloud2_to_numpy(cdr(pointcloud2_from_numpy(np.zeros((0, 3)), 0, "l", time_s=np.zeros(0)),
                                   "sensor_msgs/msg/PointCloud2"))
    assert out["xyz"].shape == (0, 3) and out["time_s"].shape == (0,)


def test_pointcloud2_nan_points_dropped_with_their_fields():
    xyz = np.array([[1, 1, 1], [np.nan, 0, 0], [2, 2, 2], [0, np.inf, 0]], dtype=float)
    msg = pointcloud2_from_numpy(xyz, T_NS, "lidar", intensity=[1, 2, 3, 4])
    assert msg.is_dense is False  # a cloud with invalid points is not dense
    out = pointcloud2_to_numpy(cdr(msg, "sensor_msgs/msg/PointCloud2"))
    np.testing.assert_array_equal(out["xyz"], [[1, 1, 1], [2, 2, 2]])
    np.testing.assert_array_equal(out["intensity"], [1, 3])


OUSTER_DTYPE = np.dtype({
    "names": ["x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"],
    "formats": ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2", "<u2", "<u2", "<u4"],
    "offsets": [0, 4, 8, 16, 20, 24, 26, 28, 32],
    "itemsize": 48,
})
OUSTER_FIELDS = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 16, 7), ("t", 20, 6),
                 ("reflectivity", 24, 4), ("ring", 26, 4), ("ambient", 28, 4), ("range", 32, 6)]


def test_pointcloud2_ouster_uint32_ns_time_field():
    rec = np.zeros(3, dtype=OUSTER_DTYPE)
    rec["x"], rec["y"], rec["z"] = [1, 2, np.nan], [0, 0, 0], [0.5, -0.5, 0]
    rec["intensity"] = [7, 8, 9]
    rec["t"] = [0, 50_000_000, 99_000_000]  # ns since the scan stamp
    rec["ring"] = [0, 63, 5]
    rec["range"] = [1000, 2000, 0]
    out = pointcloud2_to_numpy(cdr(cloud_msg(rec, OUSTER_FIELDS, 3), "sensor_msgs/msg/PointCloud2"))
    np.testing.assert_array_equal(out["xyz"], [[1, 0, 0.5], [2, 0, -0.5]])
    np.testing.assert_allclose(out["time_s"], [0.0, 0.05], atol=1e-12)
    np.testing.assert_array_equal(out["t"], [0, 50_000_000])  # raw field kept as well
    np.testing.assert_array_equal(out["ring"], [0, 63])
    np.testing.assert_array_equal(out["range"], [1000, 2000])
    np.testing.assert_array_equal(out["intensity"], [7, 8])


def test_pointcloud2_absolute_time_is_rebased_to_stamp():
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("timestamp", "<f8")])
    rec = np.zeros(2, dtype=dt)
    stamp_s = T_NS * 1e-9
    rec["timestamp"] = [stamp_s + 0.01, stamp_s + 0.02]
    msg = cloud_msg(rec, [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("timestamp", 12, 8)], 2)
    np.testing.assert_allclose(pointcloud2_to_numpy(msg)["time_s"], [0.01, 0.02], atol=1e-6)


def test_pointcloud2_field_names_are_not_substrings_of_xyz():
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("xy", "<f4")])
    rec = np.zeros(2, dtype=dt)
    rec["xy"] = [7, 8]
    out = pointcloud2_to_numpy(cloud_msg(rec, [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("xy", 12, 7)], 2))
    np.testing.assert_array_equal(out["xy"], [7, 8])


@pytest.mark.parametrize("pad", [0, 8])
def test_pointcloud2_organised_height_gt_1(pad):
    h, w = 2, 3
    dt = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
    rec = np.zeros((h, w), dtype=dt)
    rec["x"] = np.arange(6).reshape(h, w)
    rec["y"] = np.arange(6).reshape(h, w) * 10
    rec["z"] = [[0, 0, 0], [1, 1, 1]]
    rec["intensity"] = np.arange(6).reshape(h, w) + 100
    rec["x"][1, 1] = np.nan  # a no-return pixel of an organised cloud
    row_step = w * dt.itemsize + pad
    raw = b"".join(rec[r].tobytes() + b"\xee" * pad for r in range(h))
    msg = cloud_msg(rec.reshape(-1), [("x", 0, 7), ("y", 4, 7), ("z", 8, 7), ("intensity", 12, 7)], w,
                    height=h, row_step=row_step, data=raw)
    out = pointcloud2_to_numpy(cdr(msg, "sensor_msgs/msg/PointCloud2"))
    np.testing.assert_array_equal(out["xyz"], [[0, 0, 0], [1, 10, 0], [2, 20, 0], [3, 30, 1], [5, 50, 1]])
    np.testing.assert_array_equal(out["intensity"], [100, 101, 102, 103, 105])


def test_pointcloud2_missing_z_raises():
    rec = np.zeros(2, dtype=[("x", "<f4"), ("y", "<f4"), ("intensity", "<f4")])
    msg = cloud_msg(rec, [("x", 0, 7), ("y", 4, 7), ("intensity", 8, 7)], 2)
    with pytest.raises(MapgError, match="'z'"):
        pointcloud2_to_numpy(msg)


def test_pointcloud2_bad_messages_raise():
    rec = np.zeros(2, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4")])
    fields = [("x", 0, 7), ("y", 4, 7), ("z", 8, 7)]
    with pytest.raises(MapgError, match="datatype"):
        pointcloud2_to_numpy(cloud_msg(rec, [("x", 0, 7), ("y", 4, 7), ("z", 8, 9)], 2))
    with pytest.raises(MapgError, match="shorter"):
        pointcloud2_to_numpy(cloud_msg(rec, fields, 2, data=rec.tobytes()[:-4]))
    with pytest.raises(MapgError, match="shorter"):  # row padding declared but not present
        pointcloud2_to_numpy(cloud_msg(rec, fields, 1, height=2, row_step=20))
    with pytest.raises(MapgError, match="outside"):
        pointcloud2_to_numpy(cloud_msg(rec, [("x", 0, 7), ("y", 4, 7), ("z", 10, 7)], 2))
    big = cloud_msg(rec, fields, 2)
    big.is_bigendian = True
    with pytest.raises(MapgError, match="big-endian"):
        pointcloud2_to_numpy(big)


@pytest.mark.parametrize(
    "kwargs",
    [dict(points_xyz=np.zeros((3, 4))), dict(points_xyz=np.zeros(6)),
     dict(points_xyz=np.zeros((2, 3)), intensity=np.zeros(3)),
     dict(points_xyz=np.zeros((2, 3)), time_s=np.zeros(1))],
    ids=["Nx4", "flat", "intensity-len", "time-len"],
)
def test_pointcloud2_from_numpy_bad_shapes(kwargs):
    with pytest.raises(MapgError):
        pointcloud2_from_numpy(t_ns=0, frame_id="l", **kwargs)


# --------------------------------------------------------------------------- LaserScan


def test_laserscan_points_at_known_angles():
    # beams at -90, 0, +90, +180 deg
    ranges = [1.0, 3.0, 2.0, 1.5]
    msg = cdr(laserscan_msg(ranges, T_NS, "laser", -np.pi / 2, np.pi / 2, 0.1, 10.0, scan_time=0.1),
              "sensor_msgs/msg/LaserScan")
    assert msg.angle_max == pytest.approx(np.pi, rel=1e-6)
    assert msg.time_increment == pytest.approx(0.025)
    assert msg.scan_time == pytest.approx(0.1)
    pts = laserscan_to_points(msg)
    np.testing.assert_allclose(pts, [[0, -1], [3, 0], [0, 2], [-1.5, 0]], atol=1e-6)


def test_laserscan_invalid_returns_dropped():
    ranges = [np.inf, 0.05, 2.0, 50.0, np.nan, 1.0]
    msg = cdr(laserscan_msg(ranges, 0, "laser", 0.0, np.pi / 2, 0.1, 10.0, intensities=np.arange(6)),
              "sensor_msgs/msg/LaserScan")
    np.testing.assert_array_equal(msg.intensities, np.arange(6, dtype=np.float32))
    pts = laserscan_to_points(msg)
    # kept: index 2 (angle pi -> (-2, 0)) and index 5 (angle 5pi/2 -> (0, 1))
    np.testing.assert_allclose(pts, [[-2, 0], [0, 1]], atol=1e-6)


def test_laserscan_intensity_length_mismatch_raises():
    with pytest.raises(MapgError, match="intensities"):
        laserscan_msg([1.0, 2.0], 0, "laser", 0.0, 0.1, 0.1, 10.0, intensities=[1.0])


# --------------------------------------------------------------------------- Image


def test_image_rgb8_round_trip():
    img = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    msg = cdr(image_msg(img, T_NS, "cam", "rgb8"), "sensor_msgs/msg/Image")
    assert (msg.height, msg.width, msg.step, msg.encoding) == (2, 3, 9, "rgb8")
    assert bytes(msg.data) == bytes(range(18))
    out = image_to_numpy(msg)
    assert out.dtype == np.uint8 and out.shape == (2, 3, 3)
    np.testing.assert_array_equal(out, img)


def test_image_bgr8_reversed_on_decode():
    bgr = np.zeros((1, 2, 3), dtype=np.uint8)
    bgr[0, 0] = (10, 20, 30)  # B, G, R
    bgr[0, 1] = (1, 2, 3)
    msg = cdr(image_msg(bgr, 0, "cam", "bgr8"), "sensor_msgs/msg/Image")
    assert bytes(msg.data) == bytes([10, 20, 30, 1, 2, 3])  # wire order is B, G, R
    out = image_to_numpy(msg)
    np.testing.assert_array_equal(out[0, 0], [30, 20, 10])
    np.testing.assert_array_equal(out[0, 1], [3, 2, 1])
    assert out.flags.c_contiguous


def test_image_16uc1_bytes_and_round_trip():
    depth = np.array([[0x0102, 1000], [65535, 0]], dtype=np.uint16)
    msg = cdr(image_msg(depth, 0, "depth", "16UC1"), "sensor_msgs/msg/Image")
    assert msg.step == 4 and msg.is_bigendian == 0
    assert bytes(msg.data) == struct.pack("<4H", 0x0102, 1000, 65535, 0)
    out = image_to_numpy(msg)
    assert out.dtype == np.uint16 and out.shape == (2, 2)
    np.testing.assert_array_equal(out, depth)
    np.testing.assert_allclose(depth_to_metres(msg), [[0.258, 1.0], [65.535, np.nan]], rtol=1e-6)


def test_image_32fc1_round_trip_and_metres():
    depth = np.array([[1.25, -1.0, 0.0], [np.nan, 2.5, np.inf]], dtype=np.float32)
    msg = cdr(image_msg(depth, 0, "depth", "32FC1"), "sensor_msgs/msg/Image")
    assert msg.step == 12 and bytes(msg.data[:4]) == struct.pack("<f", 1.25)
    np.testing.assert_array_equal(image_to_numpy(msg), depth)
    m = depth_to_metres(msg)
    assert m.dtype == np.float32
    np.testing.assert_array_equal(m, [[1.25, np.nan, np.nan], [np.nan, 2.5, np.nan]])


def _padded_image(encoding, rows: list[bytes], width, pad, bigendian=0):
    step = len(rows[0]) + pad
    data = b"".join(r + b"\xab" * pad for r in rows)
    return msg_class("sensor_msgs/msg/Image")(header=header(0, "cam"), height=len(rows), width=width,
                                              encoding=encoding, is_bigendian=bigendian, step=step,
                                              data=np.frombuffer(data, dtype=np.uint8))


def test_image_step_with_row_padding_16uc1():
    rows = [struct.pack("<3H", 1, 2, 3), struct.pack("<3H", 4000, 5000, 6000)]
    msg = cdr(_padded_image("16UC1", rows, 3, pad=2), "sensor_msgs/msg/Image")
    assert msg.step == 8
    np.testing.assert_array_equal(image_to_numpy(msg), [[1, 2, 3], [4000, 5000, 6000]])
    np.testing.assert_allclose(depth_to_metres(msg), [[0.001, 0.002, 0.003], [4.0, 5.0, 6.0]], rtol=1e-6)


def test_image_step_with_row_padding_bgr8():
    rows = [bytes([1, 2, 3, 4, 5, 6]), bytes([7, 8, 9, 10, 11, 12])]
    out = image_to_numpy(cdr(_padded_image("bgr8", rows, 2, pad=10), "sensor_msgs/msg/Image"))
    np.testing.assert_array_equal(out, [[[3, 2, 1], [6, 5, 4]], [[9, 8, 7], [12, 11, 10]]])


def test_image_bigendian_16uc1():
    rows = [struct.pack(">2H", 258, 1000)]
    out = image_to_numpy(_padded_image("16UC1", rows, 2, pad=0, bigendian=1))
    assert out.dtype == np.uint16
    np.testing.assert_array_equal(out, [[258, 1000]])


@pytest.mark.parametrize(
    "shape, encoding",
    [((4, 5), "rgb8"), ((4, 5, 3), "16UC1"), ((4, 5, 4), "bgr8"), ((4, 5, 3), "32FC1"), ((20,), "mono8"),
     ((2, 2, 2, 3), "rgb8")],
)
def test_image_shape_not_matching_encoding_raises(shape, encoding):
    with pytest.raises(MapgError, match="does not match encoding"):
        image_msg(np.zeros(shape), 0, "cam", encoding)


def test_image_single_channel_trailing_axis_accepted():
    out = image_to_numpy(image_msg(np.full((2, 3, 1), 7, dtype=np.uint16), 0, "d", "16UC1"))
    assert out.shape == (2, 3)


@pytest.mark.parametrize("values", [[[70000.0]], [[1.7]], [[-1]], [[np.nan]]])
def test_image_values_that_do_not_fit_raise(values):
    with pytest.raises(MapgError, match="fit"):
        image_msg(np.array(values), 0, "depth", "16UC1")


def test_image_integral_values_of_other_dtype_accepted():
    out = image_to_numpy(image_msg(np.array([[1000.0, 2.0]]), 0, "depth", "16UC1"))
    np.testing.assert_array_equal(out, [[1000, 2]])


def test_image_unsupported_encoding_raises():
    with pytest.raises(MapgError, match="yuv422"):
        image_msg(np.zeros((2, 2, 2), dtype=np.uint8), 0, "cam", "yuv422")
    msg = image_msg(np.zeros((2, 2), dtype=np.uint8), 0, "cam", "mono8")
    msg.encoding = "bayer_rggb8"
    with pytest.raises(MapgError, match="bayer_rggb8"):
        image_to_numpy(msg)


def test_image_data_too_short_raises():
    msg = image_msg(np.zeros((2, 3, 3), dtype=np.uint8), 0, "cam", "rgb8")
    msg.data = msg.data[:-1]
    with pytest.raises(MapgError, match="does not match"):
        image_to_numpy(msg)
    msg = image_msg(np.zeros((2, 3, 3), dtype=np.uint8), 0, "cam", "rgb8")
    msg.step = 8  # smaller than width * 3
    with pytest.raises(MapgError):
        image_to_numpy(msg)


# --------------------------------------------------------------------------- CameraInfo


def test_camera_info_round_trip():
    K = np.array([[600.0, 0.0, 320.5], [0.0, 610.0, 240.25], [0.0, 0.0, 1.0]])
    D = [0.1, -0.2, 0.001, 0.002, 0.05]
    msg = cdr(camera_info_msg(640, 480, K, T_NS, "cam_optical", D=D), "sensor_msgs/msg/CameraInfo")
    assert (msg.width, msg.height, msg.distortion_model) == (640, 480, "plumb_bob")
    assert msg.header.frame_id == "cam_optical"
    np.testing.assert_array_equal(camera_info_K(msg), K)
    np.testing.assert_array_equal(msg.d, D)
    np.testing.assert_array_equal(np.asarray(msg.r).reshape(3, 3), np.eye(3))
    P = np.asarray(msg.p).reshape(3, 4)
    np.testing.assert_array_equal(P[:, :3], K)
    np.testing.assert_array_equal(P[:, 3], 0)


def test_camera_info_default_distortion():
    msg = cdr(camera_info_msg(4, 3, np.eye(3).reshape(-1), 0, "c"), "sensor_msgs/msg/CameraInfo")
    np.testing.assert_array_equal(msg.d, np.zeros(5))
    np.testing.assert_array_equal(camera_info_K(msg), np.eye(3))
