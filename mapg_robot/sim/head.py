"""The simulated robot's moving head and lift (sim.head): joint positions over time, the head camera's
mount from the URDF at those positions, and the messages a real AI Worker publishes for them.

head_joint2 (yaw) swings sinusoidally, head_joint1 (pitch) nods around its centre, lift_joint
(prismatic) rises on a smooth ramp. The camera pose is the URDF's chain base_link -> lift -> head
-> ZED Mini at those positions (mapg_robot.kinematics), so a mapping that follows /joint_states
through the same URDF sees the camera where it was.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mapg_robot.calibration import Calibration, urdf_path
from mapg_robot.config.sim_head import HeadMotionConfig
from mapg_robot.errors import MapgError


class HeadMotion:
    """Joint positions over time; `reference` (the calibration's reference_joints) while `cfg.moving` is off."""

    def __init__(self, cfg: HeadMotionConfig, reference: dict[str, float] | None = None):
        self.cfg = cfg
        self.still = None if cfg.moving else {j: float((reference or {}).get(j, 0.0))
                                              for j in (cfg.lift_joint, cfg.pitch_joint, cfg.pan_joint)}

    def positions(self, t_s: float) -> dict[str, float]:
        if self.still is not None:
            return dict(self.still)
        c = self.cfg
        a = min(max((t_s - c.lift_start_s) / c.lift_rise_s, 0.0), 1.0)
        ramp = 0.5 - 0.5 * math.cos(math.pi * a)
        return {c.lift_joint: c.lift_from_m + (c.lift_to_m - c.lift_from_m) * ramp,
                c.pitch_joint: c.pitch_rad + c.pitch_amplitude_rad * math.sin(2 * math.pi * t_s / c.pitch_period_s),
                c.pan_joint: c.pan_amplitude_rad * math.sin(2 * math.pi * t_s / c.pan_period_s)}


class HeadRig:
    """The URDF model with the calibration's frame names, and the head's motion."""

    def __init__(self, cfg: HeadMotionConfig, calib: Calibration, base: str):
        from mapg_robot.kinematics.model import RobotModel

        path = urdf_path(calib)
        if path is None:
            raise MapgError(f"sim.head needs the robot's URDF: calibration of '{calib.robot_id}' names none ('urdf')")
        self.model = RobotModel.load(path, aliases=calib.aliases())
        for name in (cfg.pan_joint, cfg.pitch_joint, cfg.lift_joint):
            if name not in self.model.joints:
                raise MapgError(f"sim.head moves joint '{name}', which the URDF {path} does not have")
        if not cfg.moving and not {cfg.pan_joint, cfg.pitch_joint, cfg.lift_joint} <= set(calib.reference_joints):
            raise MapgError(f"sim.head.moving is off but calibration of '{calib.robot_id}' has no reference_joints "
                            f"for {cfg.pan_joint}, {cfg.pitch_joint} and {cfg.lift_joint}")
        self.motion, self.calib, self.base, self.cfg = HeadMotion(cfg, calib.reference_joints), calib, base, cfg

    def T_base(self, frame: str, t_s: float) -> np.ndarray:
        if not self.model.has_frame(frame):
            return self.calib.T(self.base, frame)
        return self.model.T(self.base, frame, self.motion.positions(t_s))

    def tf_static(self, t_ns: int) -> Any:
        """/tf_static as robot_state_publisher sends it (the URDF's fixed joints) + calibration frames
        the URDF lacks (the simulator's 3D lidar)."""
        from mapg_robot.msgs.nav import tf_message, transform_stamped_msg

        edges = self.model.fixed_edges()
        have = {child for _, child, _ in edges}
        edges += [(p, c, T) for p, c, T in self.calib.edges() if not self.model.has_frame(c) and c not in have]
        return tf_message([transform_stamped_msg(T, p, c, t_ns) for p, c, T in edges])

    def joint_states(self, t_s: float, t_ns: int) -> Any:
        from mapg_robot.msgs.geometry import stamp_from_ns
        from mapg_robot.msgs.typestore import msg_class

        pos = self.motion.positions(t_s)
        names = sorted(pos)
        header = msg_class("std_msgs/msg/Header")(stamp=stamp_from_ns(t_ns), frame_id="")
        return msg_class("sensor_msgs/msg/JointState")(
            header=header, name=names, position=np.array([pos[n] for n in names], dtype=np.float64),
            velocity=np.zeros(0, dtype=np.float64), effort=np.zeros(0, dtype=np.float64))

    def tf(self, t_s: float, t_ns: int) -> Any:
        """The head chain's moving joints on /tf at t (what robot_state_publisher adds to /joint_states)."""
        from mapg_robot.msgs.nav import tf_message, transform_stamped_msg

        return tf_message([transform_stamped_msg(T, p, c, t_ns)
                           for p, c, T in self.model.moving_edges(self.motion.positions(t_s))])
