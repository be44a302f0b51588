"""Planar (x, y, yaw) Odometry and TF messages, built directly from the yaw angle."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class PlanarMsgs:
    """Odometry and TF messages of planar poses, built without a rotation-matrix round trip.

    Same fields and covariances as `mapg_robot.msgs.nav.odometry_msg` (whose scipy
    quaternion conversion would dominate the run time of a long log).
    """

    def __init__(self) -> None:
        from mapg_robot.msgs.nav import odometry_msg
        from mapg_robot.msgs.typestore import msg_class

        self.template = odometry_msg(np.eye(4), np.zeros(3), 0, "odom", "base_link")
        names = ("builtin_interfaces/msg/Time", "std_msgs/msg/Header", "geometry_msgs/msg/Point",
                 "geometry_msgs/msg/Quaternion", "geometry_msgs/msg/Pose", "geometry_msgs/msg/Vector3",
                 "geometry_msgs/msg/Twist", "geometry_msgs/msg/PoseWithCovariance",
                 "geometry_msgs/msg/TwistWithCovariance", "nav_msgs/msg/Odometry", "geometry_msgs/msg/Transform",
                 "geometry_msgs/msg/TransformStamped", "tf2_msgs/msg/TFMessage")
        (self.Time, self.Header, self.Point, self.Quat, self.Pose, self.Vec, self.Twist, self.PWC, self.TWC,
         self.Odom, self.Transform, self.TS, self.TF) = (msg_class(n) for n in names)

    def header(self, t: int, frame: str) -> Any:
        return self.Header(stamp=self.Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000), frame_id=frame)

    def quat(self, yaw: float) -> Any:
        return self.Quat(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))

    def odometry(self, x: float, y: float, yaw: float, vx: float, wz: float, t: int) -> Any:
        tp = self.template
        pose = self.Pose(position=self.Point(x=x, y=y, z=0.0), orientation=self.quat(yaw))
        twist = self.Twist(linear=self.Vec(x=vx, y=0.0, z=0.0), angular=self.Vec(x=0.0, y=0.0, z=wz))
        return self.Odom(header=self.header(t, "odom"), child_frame_id="base_link",
                         pose=self.PWC(pose=pose, covariance=tp.pose.covariance),
                         twist=self.TWC(twist=twist, covariance=tp.twist.covariance))

    def tf(self, x: float, y: float, yaw: float, t: int) -> Any:
        tr = self.Transform(translation=self.Vec(x=x, y=y, z=0.0), rotation=self.quat(yaw))
        return self.TF(transforms=[self.TS(header=self.header(t, "odom"), child_frame_id="base_link", transform=tr)])
