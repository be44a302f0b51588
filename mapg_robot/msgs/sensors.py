"""numpy <-> sensor_msgs converters: PointCloud2, LaserScan, Image, CameraInfo."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import header
from mapg_robot.msgs.typestore import msg_class

# sensor_msgs/PointField datatype codes -> numpy dtypes
_POINTFIELD_DTYPES = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
_DTYPE_CODES = {np.dtype(v).str: k for k, v in _POINTFIELD_DTYPES.items()}
_TIME_FIELDS = ("time", "t", "timestamp", "time_stamp")


def pointcloud2_from_numpy(
    points_xyz: np.ndarray,
    t_ns: int,
    frame_id: str,
    intensity: np.ndarray | None = None,
    time_s: np.ndarray | None = None,
) -> Any:
    """Unorganised PointCloud2 with float32 x, y, z [, intensity][, time].

    `time_s` is each point's capture time in seconds relative to the header stamp
    (the Velodyne `time` convention); readers use it to deskew.
    """
    pts = np.asarray(points_xyz, dtype=np.float32)
    if pts.ndim == 0 or pts.shape[-1] != 3:
        raise MapgError(f"points must have shape (N, 3), got {pts.shape}")
    pts = pts.reshape(-1, 3)
    names = ["x", "y", "z"]
    cols = [pts[:, 0], pts[:, 1], pts[:, 2]]
    if intensity is not None:
        names.append("intensity")
        cols.append(np.asarray(intensity, dtype=np.float32).reshape(-1))
    if time_s is not None:
        names.append("time")
        cols.append(np.asarray(time_s, dtype=np.float32).reshape(-1))
    if any(len(c) != len(pts) for c in cols):
        raise MapgError("point cloud fields have different lengths")
    rec = np.empty(len(pts), dtype=[(n, "<f4") for n in names])
    for n, c in zip(names, cols):
        rec[n] = c
    PointField = msg_class("sensor_msgs/msg/PointField")
    fields = [PointField(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate(names)]
    return msg_class("sensor_msgs/msg/PointCloud2")(
        header=header(t_ns, frame_id),
        height=1,
        width=len(pts),
        fields=fields,
        is_bigendian=False,
        point_step=4 * len(names),
        row_step=4 * len(names) * len(pts),
        data=np.frombuffer(rec.tobytes(), dtype=np.uint8),
        is_dense=bool(np.all(np.isfinite(pts))),
    )


def pointcloud2_to_numpy(msg: Any) -> dict[str, np.ndarray]:
    """Fields of a PointCloud2 as arrays: 'xyz' (N, 3) float64 and any others by name.

    Points with a non-finite coordinate are dropped. A per-point time field
    (time / t / timestamp) is returned as 'time_s', seconds relative to the stamp:
    integer fields are taken as nanoseconds (Ouster), absolute times are re-based.
    """
    if msg.is_bigendian:
        raise MapgError("big-endian PointCloud2 is not supported")
    dtype_fields = {}
    for f in msg.fields:
        if f.datatype not in _POINTFIELD_DTYPES:
            raise MapgError(f"PointCloud2 field '{f.name}' has unknown datatype {f.datatype}")
        fdt = np.dtype(_POINTFIELD_DTYPES[f.datatype])
        if f.offset + fdt.itemsize > msg.point_step:
            raise MapgError(f"PointCloud2 field '{f.name}' lies outside point_step {msg.point_step}")
        dtype_fields[f.name] = (fdt, f.offset)
    for axis in "xyz":
        if axis not in dtype_fields:
            raise MapgError(f"PointCloud2 has no '{axis}' field")
    n = int(msg.width) * int(msg.height)
    dt = np.dtype({"names": list(dtype_fields), "formats": [v[0] for v in dtype_fields.values()],
                   "offsets": [v[1] for v in dtype_fields.values()], "itemsize": int(msg.point_step)})
    raw = np.asarray(msg.data, dtype=np.uint8).tobytes()
    row_bytes = int(msg.width) * int(msg.point_step)
    needed = (int(msg.height) - 1) * int(msg.row_step) + row_bytes if n else 0
    if len(raw) < max(needed, n * int(msg.point_step)):
        raise MapgError("PointCloud2 data is shorter than its height, row_step and point_step say")
    if msg.height > 1 and msg.row_step != msg.width * msg.point_step:
        rows = [raw[r * msg.row_step : r * msg.row_step + msg.width * msg.point_step] for r in range(msg.height)]
        raw = b"".join(rows)
    rec = np.frombuffer(raw, dtype=dt, count=n)
    xyz = np.stack([rec["x"], rec["y"], rec["z"]], axis=1).astype(np.float64)
    keep = np.all(np.isfinite(xyz), axis=1)
    out = {"xyz": xyz[keep]}
    for name in dtype_fields:
        if name in ("x", "y", "z"):
            continue
        out[name] = rec[name][keep].astype(np.float64)
    for name in _TIME_FIELDS:
        if name in out:
            t = out[name]
            if np.issubdtype(dtype_fields[name][0], np.integer):
                t = t * 1e-9
            stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if t.size and np.median(t) > 1e6:  # absolute time stamps
                t = t - stamp_s
            out["time_s"] = t
            break
    return out


def laserscan_msg(
    ranges: np.ndarray,
    t_ns: int,
    frame_id: str,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    scan_time: float = 0.0,
    intensities: np.ndarray | None = None,
) -> Any:
    """LaserScan; `ranges` (N,) in metres, inf/NaN for no return (REP-117)."""
    r = np.asarray(ranges, dtype=np.float32).reshape(-1)
    n = len(r)
    if intensities is not None and np.asarray(intensities).size not in (0, n):
        raise MapgError(f"LaserScan has {n} ranges but {np.asarray(intensities).size} intensities")
    return msg_class("sensor_msgs/msg/LaserScan")(
        header=header(t_ns, frame_id),
        angle_min=float(angle_min),
        angle_max=float(angle_min + angle_increment * max(n - 1, 0)),
        angle_increment=float(angle_increment),
        time_increment=float(scan_time / n) if n else 0.0,
        scan_time=float(scan_time),
        range_min=float(range_min),
        range_max=float(range_max),
        ranges=r,
        intensities=np.asarray(intensities if intensities is not None else [], dtype=np.float32),
    )


def laserscan_to_points(msg: Any) -> np.ndarray:
    """(N, 2) points in the scan frame for the valid returns (range_min <= r <= range_max)."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    a = msg.angle_min + msg.angle_increment * np.arange(len(r))
    ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
    return np.stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])], axis=1)


_IMAGE_ENCODINGS = {"rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "mono8": (np.uint8, 1),
                    "16UC1": (np.uint16, 1), "mono16": (np.uint16, 1), "32FC1": (np.float32, 1)}


def image_msg(image: np.ndarray, t_ns: int, frame_id: str, encoding: str) -> Any:
    """Image from an (H, W, 3) uint8 colour or (H, W) uint16 / float32 depth array.

    The array is written as given: for 'bgr8' pass channels in B, G, R order.
    (`image_to_numpy` always returns colour as RGB.)
    """
    if encoding not in _IMAGE_ENCODINGS:
        raise MapgError(f"unsupported image encoding '{encoding}' (use one of {', '.join(_IMAGE_ENCODINGS)})")
    dtype, channels = _IMAGE_ENCODINGS[encoding]
    src = np.asarray(image)
    img = np.ascontiguousarray(src, dtype=dtype)
    if np.issubdtype(dtype, np.integer) and src.dtype != img.dtype and not np.array_equal(src, img):
        raise MapgError(f"image values do not fit encoding '{encoding}' ({np.dtype(dtype).name}) without change")
    if (img.ndim == 3 and img.shape[2] != channels) or (img.ndim == 2 and channels != 1) or img.ndim not in (2, 3):
        raise MapgError(f"image of shape {img.shape} does not match encoding '{encoding}'")
    h, w = img.shape[:2]
    step = w * channels * np.dtype(dtype).itemsize
    return msg_class("sensor_msgs/msg/Image")(
        header=header(t_ns, frame_id), height=h, width=w, encoding=encoding, is_bigendian=0,
        step=step, data=np.frombuffer(img.tobytes(), dtype=np.uint8),
    )


def image_to_numpy(msg: Any) -> np.ndarray:
    """(H, W, 3) uint8 for colour (bgr8 converted to rgb), (H, W) for depth/mono."""
    if msg.encoding not in _IMAGE_ENCODINGS:
        raise MapgError(f"unsupported image encoding '{msg.encoding}'")
    dtype, channels = _IMAGE_ENCODINGS[msg.encoding]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = msg.width * channels * dt.itemsize
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    if msg.step < row_bytes or data.size < msg.height * msg.step:
        raise MapgError(f"image data of {data.size} bytes does not match height {msg.height}, step {msg.step}"
                        f" and width {msg.width} for '{msg.encoding}'")
    raw = data[: msg.height * msg.step].reshape(msg.height, msg.step)[:, :row_bytes]
    img = np.ascontiguousarray(raw).view(dt).reshape(msg.height, msg.width, channels)
    if msg.encoding == "bgr8":
        img = img[:, :, ::-1]
    return np.ascontiguousarray(img[:, :, 0] if channels == 1 else img).astype(dtype, copy=False)


def depth_to_metres(msg: Any) -> np.ndarray:
    """(H, W) float32 depth in metres (16UC1 is millimetres); 0/NaN become NaN."""
    d = image_to_numpy(msg).astype(np.float32)
    if msg.encoding in ("16UC1", "mono16"):
        d = d * 1e-3
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return d


def camera_info_msg(width: int, height: int, K: np.ndarray, t_ns: int, frame_id: str,
                    D: np.ndarray | None = None) -> Any:
    """CameraInfo for a rectified pinhole camera with intrinsics K (3x3)."""
    K = np.asarray(K, dtype=np.float64).reshape(3, 3)
    P = np.zeros((3, 4))
    P[:, :3] = K
    return msg_class("sensor_msgs/msg/CameraInfo")(
        header=header(t_ns, frame_id), height=int(height), width=int(width),
        distortion_model="plumb_bob",
        d=np.asarray(D if D is not None else np.zeros(5), dtype=np.float64),
        k=K.reshape(-1), r=np.eye(3).reshape(-1), p=P.reshape(-1),
        binning_x=0, binning_y=0,
        roi=msg_class("sensor_msgs/msg/RegionOfInterest")(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def camera_info_K(msg: Any) -> np.ndarray:
    return np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
