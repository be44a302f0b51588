"""`sim.head`: the simulated AI Worker moves its head and lift along the route and publishes /joint_states."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class HeadMotionConfig(BaseModel):
    """Off by default (logs/default.mcap has a fixed head: the camera at calibration/<robot>.yaml's
    reference pose). On: the head camera's pose comes from the URDF at the joint positions below, the
    log carries /joint_states (`rate_hz`) and /tf_static the URDF's fixed joints instead of the
    constant camera mount, as on the real robot; the mapping then needs the URDF chain (mapping.tf).
    `moving: false` keeps the joints at the calibration's reference (the camera where the fixed-head
    log has it) while still publishing them."""

    model_config = ConfigDict(extra="forbid")

    enabled: bool = False
    moving: bool = Field(True, description="false: the head and lift stay at the calibration's reference_joints "
                         "and /joint_states still comes at rate_hz, as the robot's joint_state_broadcaster sends it "
                         "(what a collision monitor with joint_states: on needs)")
    pan_joint: str = "head_joint2"
    pitch_joint: str = "head_joint1"
    lift_joint: str = "lift_joint"
    pan_amplitude_rad: float = Field(0.3, ge=0, le=0.35, description="head_joint2 (yaw) swings +- this (limit 0.35)")
    pan_period_s: float = Field(9.0, gt=0.5)
    pitch_rad: float = Field(0.3491, ge=-0.23, le=0.69, description="head_joint1 (pitch, + = down) centre")
    pitch_amplitude_rad: float = Field(0.12, ge=0, le=0.45)
    pitch_period_s: float = Field(13.0, gt=0.5)
    lift_from_m: float = Field(-0.25, ge=-0.5, le=0.0, description="lift_joint at the start (prismatic, 0 = top)")
    lift_to_m: float = Field(0.0, ge=-0.5, le=0.0, description="lift_joint once it has risen")
    lift_start_s: float = Field(2.0, ge=0, description="The lift starts rising this long after the start")
    lift_rise_s: float = Field(20.0, gt=0, description="... and takes this long (a smooth ramp)")
    rate_hz: float = Field(30.0, ge=1, le=500, description="/joint_states rate")
    publish_tf: bool = Field(False, description="Also publish the head chain on /tf, as robot_state_publisher "
                             "would (off: the mapping computes it from /joint_states)")
