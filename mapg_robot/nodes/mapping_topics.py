"""What the mapping node reads (topic -> type) and the per-message helpers its callbacks use."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.pipeline import Mapper
from mapg_robot.msgs.geometry import header, ns_from_stamp
from mapg_robot.msgs.typestore import msg_class
from mapg_robot.nodes.input_queue import CLOUD, DETECTIONS, IMAGE, INFO, LASER, ODOM, TF


def input_topics(cfg, mapper: Mapper) -> dict[str, str]:
    """topic -> ROS type of everything the configured mapping stack reads."""
    t = cfg.robot.topics
    wanted = [(t.odom, ODOM), (t.tf_static, TF), (cfg.mapping.detections_topic or t.detections, DETECTIONS)]
    fe, kind = mapper.frontend, cfg.mapping.odom.frontend
    if kind == "scan2d":
        wanted += [(s, LASER) for s in fe.topics] + [(fe.odom_topic, ODOM), (fe.tf_static_topic, TF)]
    elif kind == "lidar3d":
        wanted.append((fe.topic, CLOUD))
    else:
        wanted += [(topic, INFO if k == "info" else IMAGE) for topic, k in fe.kinds.items()]
    cam = cfg.robot.camera
    if cam is not None and kind != "rgbd":  # the RGB image + intrinsics give fused objects their colours
        wanted += [(cam.rgb_topic, IMAGE), (cam.info_topic, INFO)]
        if not mapper.ignores(cam.depth_topic):  # the depth obstacle layer
            wanted.append((cam.depth_topic, IMAGE))
    if cfg.mapping.tf.dynamic and cfg.mapping.tf.joint_states != "off":  # the head/lift chain through the URDF
        wanted.append((cfg.mapping.tf.joint_states_topic, "sensor_msgs/msg/JointState"))
    out: dict[str, str] = {}
    for topic, msgtype in wanted:
        if out.setdefault(topic, msgtype) != msgtype:
            raise MapgError(f"topic {topic} is configured both as {out[topic]} and as {msgtype}")
    return out


def header_stamp_ns(msg: Any) -> int | None:
    """The sensor stamp of a message (its header, or a TFMessage's first transform); None if it has none."""
    h = getattr(msg, "header", None)
    if h is None:
        tfs = getattr(msg, "transforms", None)
        h = tfs[0].header if tfs else None
    return ns_from_stamp(h.stamp) if h is not None else None


def planar_pose_in_map(T_map_odom: np.ndarray, pose_odom: Any, stamp_ns: int, frame_id: str) -> Any:
    """geometry_msgs/PoseStamped of T_map_odom * pose_odom for a planar T_map_odom (yaw only).

    The correction from the pose graph is SE(2), so this composes quaternions by hand; it runs
    for every /odom message in a Zenoh callback, where the general path (scipy) costs ~0.2 ms.
    """
    c, s = float(T_map_odom[0, 0]), float(T_map_odom[1, 0])
    half = 0.5 * math.atan2(s, c)
    cz, sz = math.cos(half), math.sin(half)
    p, q = pose_odom.position, pose_odom.orientation
    Pose, Point, Quaternion = (msg_class(f"geometry_msgs/msg/{n}") for n in ("Pose", "Point", "Quaternion"))
    pose = Pose(position=Point(x=c * p.x - s * p.y + float(T_map_odom[0, 3]), y=s * p.x + c * p.y + float(T_map_odom[1, 3]),
                               z=p.z + float(T_map_odom[2, 3])),
                orientation=Quaternion(x=cz * q.x - sz * q.y, y=cz * q.y + sz * q.x, z=cz * q.z + sz * q.w,
                                       w=cz * q.w - sz * q.z))
    return msg_class("geometry_msgs/msg/PoseStamped")(header=header(stamp_ns, frame_id), pose=pose)
