"""numpy <-> nav_msgs / geometry_msgs / tf2_msgs / std_msgs converters."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import header, pose_msg, pose_to_matrix, se2_matrix, transform_msg, vector3
from mapg_robot.msgs.typestore import msg_class


def twist_msg(vx: float, vy: float, wz: float) -> Any:
    """geometry_msgs/Twist for a planar base: m/s along base_link x, y and rad/s about z."""
    return msg_class("geometry_msgs/msg/Twist")(linear=vector3((vx, vy, 0.0)), angular=vector3((0.0, 0.0, wz)))


def twist_to_array(msg: Any) -> np.ndarray:
    """(3,) vx, vy, wz."""
    return np.array([msg.linear.x, msg.linear.y, msg.angular.z], dtype=np.float64)


def pose_stamped_msg(T: np.ndarray, t_ns: int, frame_id: str) -> Any:
    return msg_class("geometry_msgs/msg/PoseStamped")(header=header(t_ns, frame_id), pose=pose_msg(T))


def transform_stamped_msg(T_parent_child: np.ndarray, parent: str, child: str, t_ns: int) -> Any:
    return msg_class("geometry_msgs/msg/TransformStamped")(
        header=header(t_ns, parent), child_frame_id=child, transform=transform_msg(T_parent_child)
    )


def tf_message(transforms: list[Any]) -> Any:
    return msg_class("tf2_msgs/msg/TFMessage")(transforms=list(transforms))


def odometry_msg(
    T_odom_base: np.ndarray,
    velocity_base: np.ndarray,
    t_ns: int,
    frame_id: str = "odom",
    child_frame_id: str = "base_link",
    pose_cov_diag: tuple[float, ...] = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3),
    twist_cov_diag: tuple[float, ...] = (1e-3, 1e-3, 1e6, 1e6, 1e6, 1e-3),
) -> Any:
    """nav_msgs/Odometry; `velocity_base` (3,) is vx, vy, wz in the child frame."""
    v = np.asarray(velocity_base, dtype=float).reshape(-1)
    if v.size != 3:
        raise MapgError(f"odometry velocity must be (vx, vy, wz), got {v.size} values")
    covs = []
    for what, diag in (("pose", pose_cov_diag), ("twist", twist_cov_diag)):
        d = np.asarray(diag, dtype=np.float64).reshape(-1)  # float64: rosbags writes array bytes as given
        if d.size != 6:
            raise MapgError(f"odometry {what} covariance diagonal must have 6 values, got {d.size}")
        covs.append(np.diag(d).reshape(-1))
    PoseWithCovariance = msg_class("geometry_msgs/msg/PoseWithCovariance")
    TwistWithCovariance = msg_class("geometry_msgs/msg/TwistWithCovariance")
    return msg_class("nav_msgs/msg/Odometry")(
        header=header(t_ns, frame_id),
        child_frame_id=child_frame_id,
        pose=PoseWithCovariance(pose=pose_msg(T_odom_base), covariance=covs[0]),
        twist=TwistWithCovariance(twist=twist_msg(v[0], v[1], v[2]), covariance=covs[1]),
    )


def odometry_to_matrix(msg: Any) -> np.ndarray:
    return pose_to_matrix(msg.pose.pose)


def path_msg(T_list: list[np.ndarray], t_ns: int, frame_id: str = "map") -> Any:
    return msg_class("nav_msgs/msg/Path")(
        header=header(t_ns, frame_id), poses=[pose_stamped_msg(T, t_ns, frame_id) for T in T_list]
    )


def path_to_matrices(msg: Any) -> list[np.ndarray]:
    return [pose_to_matrix(p.pose) for p in msg.poses]


def occupancy_grid_msg(grid: np.ndarray, resolution: float, origin_xy: tuple[float, float], t_ns: int,
                       frame_id: str = "map", origin_yaw: float = 0.0) -> Any:
    """OccupancyGrid from an (H, W) int8 array in ROS semantics: 0 free, 100 occupied, -1 unknown.

    Row 0 is the grid's lowest y (the cell at `origin_xy`), as nav_msgs defines it.
    """
    g = np.asarray(grid)
    if g.ndim != 2:
        raise MapgError("occupancy grid must be a 2D array")
    if g.dtype.kind not in "iuf":
        raise MapgError(f"occupancy grid must be numeric, got dtype {g.dtype}")
    if g.size and (not np.all(np.isfinite(g)) or np.any(g != np.round(g)) or g.min() < -1 or g.max() > 100):
        raise MapgError("occupancy values must be integers: -1 (unknown) or in 0..100")
    MapMetaData = msg_class("nav_msgs/msg/MapMetaData")
    info = MapMetaData(
        map_load_time=header(t_ns, frame_id).stamp,
        resolution=float(resolution),
        width=int(g.shape[1]),
        height=int(g.shape[0]),
        origin=pose_msg(se2_matrix(origin_xy[0], origin_xy[1], origin_yaw)),
    )
    return msg_class("nav_msgs/msg/OccupancyGrid")(
        header=header(t_ns, frame_id), info=info, data=g.astype(np.int8).reshape(-1)
    )


def occupancy_grid_to_numpy(msg: Any) -> tuple[np.ndarray, float, tuple[float, float]]:
    """(grid (H, W) int8, resolution, origin_xy)."""
    info = msg.info
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != info.width * info.height:
        raise MapgError("OccupancyGrid data size does not match width*height")
    o = info.origin.position
    return data.reshape(info.height, info.width), float(info.resolution), (float(o.x), float(o.y))


def string_msg(text: str) -> Any:
    return msg_class("std_msgs/msg/String")(data=str(text))
