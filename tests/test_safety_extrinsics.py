"""The collision monitor's sources on moving joints: the AI Worker's head camera from the URDF at the newest
/joint_states (calibration/ai_worker.yaml + ai_worker.urdf), the base lidars constant; over loopback Zenoh, a
depth camera whose head has panned puts the obstacle where it is."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.errors import MapgError
from mapg_robot.safety.extrinsics import SourceExtrinsics

CAL = load_calibration("ai_worker")
CAM = "zed_left_camera_optical_frame"


@pytest.fixture(scope="module")
def ext():
    return SourceExtrinsics(CAL, "base_link", max_age_s=0.2)


def _fresh(ext, positions: dict[str, float], stamp_s: float = 100.0) -> SourceExtrinsics:
    e = SourceExtrinsics(CAL, "base_link", 0.2, model=ext.model)
    e.joint_state(list(positions), list(positions.values()), stamp_s)
    return e


def test_the_head_camera_hangs_on_the_head_and_lift_joints_and_the_lidars_on_none(ext):
    assert set(ext.joints_of(CAM)) == {"head_joint1", "head_joint2", "lift_joint"}
    assert ext.joints_of("lidar_l_link") == ()
    assert np.allclose(ext.T("lidar_l_link", 0.0), CAL.T("base_link", "lidar_l_link"))


def test_at_the_reference_joints_the_urdf_gives_the_calibrated_pose(ext):
    e = _fresh(ext, dict(CAL.reference_joints))
    assert np.allclose(e.T(CAM, 100.05), CAL.T("base_link", CAM), atol=1e-5)


def test_a_panned_head_turns_the_camera_by_the_pan(ext):
    ref = dict(CAL.reference_joints)
    T0 = _fresh(ext, ref).T(CAM, 100.0)
    T1 = _fresh(ext, {**ref, "head_joint2": 0.3}).T(CAM, 100.0)
    z0, z1 = T0[:3, 2], T1[:3, 2]  # the optical axis in base_link
    yaw = math.atan2(z1[1], z1[0]) - math.atan2(z0[1], z0[0])
    assert abs(abs(yaw) - 0.3) < 0.02, yaw


def test_unknown_or_stale_joints_are_one_sentence(ext):
    e = SourceExtrinsics(CAL, "base_link", 0.2, model=ext.model)
    with pytest.raises(MapgError, match="no /joint_states for .*head_joint"):
        e.T(CAM, 100.0)
    e.joint_state(["head_joint1", "head_joint2"], [0.35, 0.0], 100.0)
    with pytest.raises(MapgError, match="no /joint_states for lift_joint"):
        e.T(CAM, 100.0)
    e.joint_state(["lift_joint"], [-0.09], 100.0)  # a second JointState with the rest: merged
    e.T(CAM, 100.1)
    with pytest.raises(MapgError, match=r"is 0\.50 s away from the sample .*joint_state_max_age_s 0\.2"):
        e.T(CAM, 100.5)
    with pytest.raises(MapgError, match="2 names but 1 positions"):
        e.joint_state(["a", "b"], [0.0], 100.0)


def test_a_head_pitched_down_sees_the_floor_as_floor_only_with_its_joint_states(loopback_endpoint):
    """The head camera pitched down 0.65 rad (looking at a table) sees bare floor. Placed with the joint
    states, that is floor: the base may drive. Placed at the reference pitch (0.35 rad, what the constant
    calibration assumes) the same pixels land 0.2-0.6 m above the floor 1-2 m ahead: phantom obstacles that
    hold back a base driving at 0.8 m/s. Without any joint state the samples are refused, named, and the base stops (no fresh source)."""
    from drivers import registry
    from drivers.base import BaseCommand
    from drivers.monitored_base import monitored
    from mapg_robot.bus import Bus
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.config.collision import CollisionMonitorConfig, CollisionSourceConfig
    from mapg_robot.config.robot import RobotConfig
    from mapg_robot.msgs.geometry import stamp_from_ns
    from mapg_robot.msgs.sensors import camera_info_msg, image_msg
    from mapg_robot.msgs.typestore import msg_class
    from tests.conftest import wait_for

    robot_cfg = RobotConfig()
    robot = Bus(BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="robot"))
    us = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="mapg"))
    cfg = CollisionMonitorConfig(enabled=True, joint_states="on", joint_state_max_age_s=0.5, sources=[CollisionSourceConfig(
        name="head_depth", type="depth", topic="/depth", info_topic="/depth_info", timeout_s=1.0)])
    driver = monitored(registry.make({"type": "zenoh_base"}, bus=us, base=robot_cfg.base), cfg, robot_cfg, us, CAL)
    try:
        true_joints = {**CAL.reference_joints, "head_joint1": 0.65}
        T = driver.extrinsics.model.T("base_link", CAM, true_joints)
        W, H, f = 64, 48, 40.0
        K = np.array([[f, 0, W / 2], [0, f, H / 2], [0, 0, 1.0]])
        u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
        rays = np.stack([(u - K[0, 2]) / f, (v - K[1, 2]) / f, np.ones_like(u)], -1) @ T[:3, :3].T
        with np.errstate(divide="ignore"):
            depth = np.where(rays[..., 2] < 0, -T[2, 3] / rays[..., 2], 0.0)  # the floor z = 0 (depth = optical z)
        depth[(depth > 2.5) | (depth < 0)] = 0.0
        pubs = {"img": robot.publisher("/depth", "sensor_msgs/msg/Image"),
                "info": robot.publisher("/depth_info", "sensor_msgs/msg/CameraInfo"),
                "js": robot.publisher("/joint_states", "sensor_msgs/msg/JointState")}
        assert all(p.wait_for_subscribers(5.0) for p in pubs.values())

        def check(joints: dict[str, float] | None):
            now = time.time_ns()
            if joints is not None:
                hdr = msg_class("std_msgs/msg/Header")(stamp=stamp_from_ns(now), frame_id="")
                pubs["js"].publish(msg_class("sensor_msgs/msg/JointState")(
                    header=hdr, name=list(joints), position=np.array(list(joints.values())),
                    velocity=np.zeros(0), effort=np.zeros(0)))
            pubs["info"].publish(camera_info_msg(W, H, K, now, CAM))
            pubs["img"].publish(image_msg(depth.astype(np.float32), now, CAM, "32FC1"))
            return driver.send(BaseCommand(0.8, 0.0, 0.0)), driver.collision_state()

        sent, st = wait_for(lambda: (r := check(None)) and "no /joint_states" in str(
            r[1]["sources"]["head_depth"].get("error")) and r, 10.0, "the samples refused for want of joint states")
        assert sent == BaseCommand() and st["sources"]["head_depth"]["points"] == 0
        sent, st = wait_for(lambda: (r := check(true_joints)) and r[1]["action"] == "pass" and r, 10.0,
                            "the floor seen as floor")
        assert sent.vx > 0.0 and "error" not in st["sources"]["head_depth"], st  # let through (clamped from rest)
        assert st["sources"]["head_depth"]["age_s"] < 1.0
        sent, st = wait_for(lambda: (r := check(dict(CAL.reference_joints))) and r[1]["action"] != "pass" and r,
                            10.0, "the floor misplaced at the reference pitch")
        assert st["source"] == "head_depth" and st["ratio"] < 1.0 and st["sources"]["head_depth"]["points"] > 0, st
    finally:
        driver.close()
        us.close()
        robot.close()


def test_auto_uses_the_calibration_until_the_first_joint_state_and_off_never_uses_them(ext):
    ref_T = CAL.T("base_link", CAM)
    auto = SourceExtrinsics(CAL, "base_link", 0.2, model=ext.model, mode="auto")
    assert np.allclose(auto.T(CAM, 100.0), ref_T) and auto.pose_source(CAM) == "calibration (no /joint_states yet)"
    auto.joint_state(["head_joint1", "head_joint2", "lift_joint"], [0.65, 0.0, -0.09], 100.0)
    assert not np.allclose(auto.T(CAM, 100.1), ref_T) and auto.pose_source(CAM) == "joint_states"
    with pytest.raises(MapgError, match="away from the sample"):  # seen once: required from then on
        auto.T(CAM, 101.0)
    off = SourceExtrinsics(CAL, "base_link", 0.2, mode="off")
    off.joint_state(["head_joint1"], [0.65], 100.0)
    assert np.allclose(off.T(CAM, 100.0), ref_T) and off.pose_source(CAM) == "calibration"
