"""Where a collision-monitor source is on the robot at a sample's stamp: T_base_frame.

The calibration (calibration/<robot>.yaml) holds every frame at the robot's reference joint positions.
A frame carried by a moving joint (the AI Worker's head camera on head_joint1/2 and the lift) moves
with /joint_states: for those the monitor uses the URDF's forward kinematics at the newest joint
positions, as the mapping does (mapping.tf), and refuses a sample whose joints' newest positions are
more than `max_age_s` away from it (no joint state, or a stale one: where the camera looked is
unknown, so its points are not used and the source goes stale, which stops a driving base). A depth
camera on a panning head never puts an obstacle where it is not. Frames no moving joint carries (the
base lidars), and every frame of a robot without a URDF, are the calibration's constants.

`mode` (collision_monitor.joint_states): "on" requires the joint states from the start; "auto" uses
the calibrated reference pose until the first JointState that carries the frame's joints (a simulator
or a robot with a fixed head publishes none) and requires them from then on; "off" never uses them.
`pose_source(frame)` says which one placed the frame's last sample.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from mapg_robot.errors import CalibrationError, MapgError


class SourceExtrinsics:
    """T_base_frame of sample frames; `joint_state(names, positions, stamp_s)` feeds the moving joints."""

    def __init__(self, calibration: Any, base_frame: str, max_age_s: float, model: Any = None, mode: str = "on"):
        from mapg_robot.calibration import urdf_path

        self.calibration, self.base, self.max_age_s, self.mode = calibration, base_frame, max_age_s, mode
        if mode == "off":
            model = None
        elif model is None and (path := urdf_path(calibration)) is not None and path.exists():
            from mapg_robot.kinematics.model import RobotModel

            model = RobotModel.load(path, aliases=calibration.aliases())
        self.model = model
        self._constant: dict[str, np.ndarray] = {}
        self._joints: dict[str, tuple[str, ...]] = {}  # frame -> the moving joints (JointState names) it hangs on
        self._lock = threading.Lock()
        self._q: dict[str, tuple[float, float]] = {}  # joint -> (position, stamp s)

    def pose_source(self, frame: str) -> str:
        """How `frame` is placed now: 'calibration', 'calibration (no /joint_states yet)' or 'joint_states'."""
        joints = self.joints_of(frame)
        if not joints:
            return "calibration"
        with self._lock:
            seen = any(n in self._q for n in joints)
        return "joint_states" if seen or self.mode == "on" else "calibration (no /joint_states yet)"

    @property
    def has_moving_joints(self) -> bool:
        return self.model is not None and bool(self.model.moving_joint_names())

    def joints_of(self, frame: str) -> tuple[str, ...]:
        """The JointState names whose positions place `frame` relative to the base (empty: a constant frame)."""
        got = self._joints.get(frame)
        if got is None:
            got = ()
            m = self.model
            if m is not None and m.has_frame(frame) and m.has_frame(self.base):
                from mapg_robot.kinematics.model import MOVING

                try:
                    chain = m.chain_joints(frame, to=self.base)
                except CalibrationError:  # the base is not above the frame: through the root
                    chain = m.chain_joints(frame) + m.chain_joints(self.base)
                got = tuple(dict.fromkeys(j.mimic[0] if j.mimic else j.name for j in chain if j.type in MOVING))
            self._joints[frame] = got
        return got

    def joint_state(self, names: list[str], positions: list[float], stamp_s: float) -> None:
        """One JointState (robots publish several, each with some of the joints): merged by name."""
        if len(names) != len(positions):
            raise MapgError(f"a JointState has {len(names)} names but {len(positions)} positions")
        with self._lock:
            for n, q in zip(names, positions):
                if math.isfinite(q):
                    self._q[str(n)] = (float(q), stamp_s)

    def T(self, frame: str, stamp_s: float) -> np.ndarray:
        """T_base_frame for a sample in `frame` stamped `stamp_s` (wall-clock seconds); MapgError when a
        moving joint's position at that time is unknown (CalibrationError for a frame nobody knows)."""
        joints = self.joints_of(frame)
        with self._lock:
            q = {n: self._q.get(n) for n in joints}
        if not joints or (self.mode == "auto" and all(v is None for v in q.values())):
            T = self._constant.get(frame)
            if T is None:
                T = self._constant[frame] = self.calibration.T(self.base, frame)
            return T
        missing = [n for n, v in q.items() if v is None]
        if missing:
            raise MapgError(f"no /joint_states for {', '.join(missing)} yet: where '{frame}' points is unknown")
        worst = max(joints, key=lambda n: abs(stamp_s - q[n][1]))
        if abs(stamp_s - q[worst][1]) > self.max_age_s:
            raise MapgError(f"the newest /joint_states position of {worst} is {abs(stamp_s - q[worst][1]):.2f} s "
                            f"away from the sample (collision_monitor.joint_state_max_age_s {self.max_age_s:g}): "
                            f"where '{frame}' pointed is unknown")
        return self.model.T(self.base, frame, {n: v[0] for n, v in q.items()})
