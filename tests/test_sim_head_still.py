"""`sim.head.moving: false` (configs/ai_worker.yaml): the simulated AI Worker publishes /joint_states as the
robot's joint_state_broadcaster does while its head stays where the fixed-head simulator has the camera."""

from __future__ import annotations

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.config.sim_head import HeadMotionConfig
from mapg_robot.errors import MapgError
from mapg_robot.sim.head import HeadRig

CAM = "zed_left_camera_optical_frame"


def test_a_still_head_sends_the_reference_joints_and_keeps_the_calibrated_camera_pose():
    calib = load_calibration("ai_worker")
    rig = HeadRig(HeadMotionConfig(enabled=True, moving=False), calib, "base_link")
    for t in (0.0, 7.3, 61.0):  # a moving head would have swung, nodded and lifted by now
        msg = rig.joint_states(t, int(t * 1e9))
        assert dict(zip(msg.name, msg.position)) == pytest.approx(calib.reference_joints)
        np.testing.assert_allclose(rig.T_base(CAM, t), calib.T("base_link", CAM), atol=1e-5)
    moving = HeadRig(HeadMotionConfig(enabled=True), calib, "base_link")
    assert not np.allclose(moving.T_base(CAM, 7.3), calib.T("base_link", CAM), atol=1e-3)


def test_a_still_head_needs_reference_joints_in_the_calibration():
    calib = load_calibration("ai_worker").model_copy(update={"reference_joints": {}})
    with pytest.raises(MapgError, match="reference_joints"):
        HeadRig(HeadMotionConfig(enabled=True, moving=False), calib, "base_link")
