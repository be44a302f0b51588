"""Simulator settings: world seed, route speed, sensor profile, noise and detector error rates.

Two profiles fix the sensor rates and resolutions:

- `default`: the committed CI log; modest rates so that ~80 s fit in a few MB
  (2D scans 10 Hz, /odom 30 Hz, head RGB-D 160x90 at 2 Hz with 16UC1 depth, no 3D lidar).
- `full`: every sensor of the robot config at its own rate and resolution, plus a
  16-ring 3D lidar at 10 Hz with per-point time (large logs, written to `cache/`).

Any field of `sensors` left at None takes the profile's value, so an override such as
`sensors: {camera_rate_hz: 5}` survives a switch of profile.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from mapg_robot.config.robot import CameraConfig, Lidar3DConfig, RobotConfig
from mapg_robot.config.sim_head import HeadMotionConfig

SIM_PROFILES = ("default", "full")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SensorSettings(_Strict):
    """Rates and resolutions for one run; None = the profile's value (see `SimConfig.sensor_settings`)."""

    scan_rate_hz: float | None = Field(None, gt=0, le=50)
    odom_rate_hz: float | None = Field(None, gt=0, le=200)
    clock_rate_hz: float | None = Field(None, gt=0, le=1000)
    camera: bool | None = Field(None, description="Publish the head RGB-D camera (and detections)")
    camera_rate_hz: float | None = Field(None, gt=0, le=60)
    camera_width: int | None = Field(None, ge=16, le=640)
    camera_height: int | None = Field(None, ge=16, le=360)
    depth_encoding: Literal["16UC1", "32FC1"] | None = None
    lidar_3d: bool | None = Field(None, description="Publish a 3D lidar (robot.lidar_3d or the calibration's lidar_3d_link)")
    lidar_3d_rate_hz: float | None = Field(None, gt=0, le=50)
    lidar_3d_columns: int | None = Field(None, ge=16, le=8192)


class ResolvedSensors(_Strict):
    """Sensor settings with every value decided."""

    scan_rate_hz: float
    odom_rate_hz: float
    clock_rate_hz: float
    camera: bool
    camera_rate_hz: float
    camera_width: int
    camera_height: int
    depth_encoding: Literal["16UC1", "32FC1"]
    lidar_3d: bool
    lidar_3d_rate_hz: float
    lidar_3d_columns: int


class NoiseConfig(_Strict):
    """Sensor and odometry noise (1-sigma values). `enabled: false` makes every sensor exact."""

    enabled: bool = True
    lidar_2d_range_std: float | None = Field(None, ge=0, description="m; None = robot.lidars_2d[*].range_noise_std "
                                             "(0.01); Hokuyo / SICK datasheets: +-30-40 mm, 1 sigma 20 mm "
                                             "(REALISTIC_NOISE 0.02)")
    lidar_3d_range_std: float | None = Field(None, ge=0, description="m; None = robot.lidar_3d.range_noise_std")
    range_quantum: float = Field(2.0 ** -10, ge=0, description="Lidar/depth quantisation step (m); 0 = none")
    depth_std_base: float = Field(0.003, ge=0, description="Depth noise at 0 m (m)")
    depth_std_quad: float = Field(0.004, ge=0, description="Depth noise growth (m per m^2), stereo-like")
    depth_noise_block: int = Field(4, ge=1, le=64, description="Depth noise is shared by b x b pixel patches (stereo window)")
    odom_scale_std: float = Field(0.015, ge=0, description="Per-run wheel odometry scale error (relative; wheel "
                                  "slip, tyre wear); real bases slip 1-5 %: REALISTIC_NOISE uses 0.03")
    odom_yaw_scale_std: float = Field(0.01, ge=0, description="Per-run yaw-rate scale error (relative); "
                                      "REALISTIC_NOISE 0.03")
    odom_yaw_bias_std: float = Field(0.002, ge=0, description="Per-run yaw-rate bias (rad/s); REALISTIC_NOISE 0.005")
    odom_vel_std: float = Field(0.01, ge=0, description="White noise on measured vx, vy (m/s)")
    odom_yaw_rate_std: float = Field(0.005, ge=0, description="White noise on measured yaw rate (rad/s)")


#: `mapg bench motion --realistic` / `realistic_noise()`: sensor and odometry noise at real-robot values.
#: Sources: 2D lidar range noise — Hokuyo UTM-30LX datasheet accuracy +-30 mm (0.1-10 m), UST-10LX +-40 mm,
#: SICK TiM571 statistical error (1 sigma) 20 mm: sigma 20 mm (the default profile: robot.lidars_2d 10 mm).
#: Wheel odometry — slip of typical wheeled indoor bases on hard floors is 1-5 % of the distance
#: (Borenstein & Feng, UMBmark, 1996; ROS Nav tuning guides quote 1-5 %): per-run scale error sigma 3 %
#: (68 % of runs within +-3 %, 95 % within +-6 %) on vx, vy and on the yaw rate (turning slips more on skid /
#: swerve bases), yaw-rate bias 0.005 rad/s (~0.3 deg/s, wheel-only yaw), white noise 0.02 m/s, 0.01 rad/s.
REALISTIC_NOISE: dict[str, float] = {"lidar_2d_range_std": 0.02, "lidar_3d_range_std": 0.03,
                                     "odom_scale_std": 0.03, "odom_yaw_scale_std": 0.03, "odom_yaw_bias_std": 0.005,
                                     "odom_vel_std": 0.02, "odom_yaw_rate_std": 0.01}


def realistic_noise(noise: "NoiseConfig") -> "NoiseConfig":
    """`noise` with REALISTIC_NOISE's values (enabled)."""
    return noise.model_copy(update={"enabled": True, **REALISTIC_NOISE})


class DetectorConfig(_Strict):
    """The simulated open-vocabulary 3D detector on the head camera."""

    enabled: bool = True
    miss_prob: float = Field(0.1, ge=0, le=1, description="Probability a visible object is not reported")
    false_positives_per_frame: float = Field(0.05, ge=0, le=10, description="Poisson rate of spurious boxes")
    synonym_prob: float = Field(0.15, ge=0, le=1, description="Top label is a synonym ('couch' for sofa)")
    confusion_prob: float = Field(0.08, ge=0, le=1, description="Top label is a confusable class, true one second")
    second_hypothesis_prob: float = Field(0.3, ge=0, le=1, description="Add a lower-scored confusable hypothesis")
    front_flip_prob: float = Field(0.03, ge=0, le=1, description="Reported front is turned by 180 degrees")
    symmetric_yaw: bool = Field(True, description="Objects without a front come with any of their 4 box headings")
    position_std: float = Field(0.03, ge=0, description="Box center noise at 0 m (m)")
    position_std_per_m: float = Field(0.015, ge=0, description="Box center noise growth per metre of range")
    yaw_std_deg: float = Field(5.0, ge=0, le=180)
    size_rel_std: float = Field(0.08, ge=0, le=1)
    min_pixels: int = Field(12, ge=1, description="Minimum visible pixels of an object")
    min_area_fraction: float = Field(0.002, ge=0, le=1, description="Minimum visible pixels as a fraction of the image")
    max_range: float = Field(8.0, gt=0, description="Objects farther than this (m) are not detected")


class MotionConfig(_Strict):
    """The scripted route: speed and turn limits of the ground-truth trajectory."""

    speed_mps: float = Field(0.6, gt=0, le=1.5)
    accel_mps2: float = Field(0.4, gt=0, le=0.5)
    lateral_accel_mps2: float = Field(0.3, gt=0, le=2.0)
    yaw_rate_max: float = Field(1.0, gt=0, le=1.7, description="rad/s")
    yaw_accel_max: float = Field(1.2, gt=0, le=1.5, description="rad/s^2")
    clearance_margin: float = Field(0.12, ge=0.02, le=1.0, description="Planned clearance beyond the footprint radius (m)")
    dwell_s: float = Field(0.6, ge=0, le=10, description="Pause at each room's visit point")
    rate_hz: float = Field(50.0, ge=20, le=200, description="Ground-truth trajectory sample rate")


class LiveConfig(_Strict):
    """`mapg sim --live`: the simulator as a robot stand-in on the bus (Twist in, sensors out).

    Sim time runs at `rate` times the wall clock from the wall-clock time of the start, so at
    rate 1 the stamps are wall-clock stamps. Sensor rates come from the sim profile.
    """

    rate: float = Field(1.0, gt=0, le=100, description="Sim seconds per wall second (1 = real time)")
    physics_rate_hz: float = Field(100.0, ge=20, le=1000, description="Base integration and collision rate")
    cmd_latency_s: float = Field(0.04, ge=0, le=1.0, description="Delay from a Twist's arrival to the wheels")
    start_pose: tuple[float, float, float] | None = Field(None, description="x, y (m), yaw (rad) in map; None = the world's start")
    collision_radius: float | None = Field(None, gt=0, le=5.0, description="Robot disc (m) that collides; None = robot.base.footprint_radius")
    rgbd: bool = Field(True, description="Publish the head RGB-D images + CameraInfo, as the robot does (object "
                       "colours, the depth obstacle layer); false saves the sim's CPU (detections run either way)")
    ground_truth_topic: str = "/mapg/sim/ground_truth"
    ground_truth_rate_hz: float = Field(50.0, gt=0, le=500)
    tf_static_period_s: float = Field(1.0, gt=0, le=60, description="/tf_static is re-sent this often for late joiners")
    scene_graph_key: str = "mapg/sim/scene_graph"
    status_key: str = "mapg/sim/status"
    gt_dir: str = Field("cache/sim_live", description="Where the ground-truth occupancy PGM/YAML of the world is written")
    nice: int = Field(-10, ge=-20, le=19, description="Nice value `mapg sim --live` gives its process when permitted "
                      "(0 = leave it): the simulated robot stands in for a base and sensors with a computer of their "
                      "own, so a busy machine should delay the nodes, not the robot's /odom, scans and wheels")


class SimConfig(_Strict):
    """One simulated run. Same config (and robot) -> byte-identical log and ground truth."""

    seed: int = Field(7, ge=0, le=2**63 - 1)
    profile: Literal["default", "full"] = "default"
    duration_s: float | None = Field(None, gt=0, le=3600, description="None = the whole route (~70-100 s)")
    start_time_s: float = Field(1_700_000_000.0, ge=0, description="Epoch of the first message")
    motion: MotionConfig = MotionConfig()
    sensors: SensorSettings = SensorSettings()
    noise: NoiseConfig = NoiseConfig()
    detector: DetectorConfig = DetectorConfig()
    body_radius: float = Field(0.22, ge=0, le=1.0, description="Robot column that shadows the 2D lidars (m)")
    live: LiveConfig = LiveConfig()
    head: HeadMotionConfig = HeadMotionConfig()

    def sensor_settings(self, robot: RobotConfig) -> ResolvedSensors:
        """The profile's rates and resolutions with every non-None `sensors` field applied."""
        cam = robot.camera or CameraConfig()
        lidar3d = robot.lidar_3d or Lidar3DConfig()
        scan_rate = robot.lidars_2d[0].rate_hz if robot.lidars_2d else 10.0
        if self.profile == "default":
            base = dict(scan_rate_hz=scan_rate, odom_rate_hz=30.0, clock_rate_hz=20.0, camera=robot.camera is not None,
                        camera_rate_hz=2.0, camera_width=160, camera_height=90, depth_encoding="16UC1",
                        lidar_3d=False, lidar_3d_rate_hz=lidar3d.rate_hz, lidar_3d_columns=lidar3d.columns)
        else:
            base = dict(scan_rate_hz=scan_rate, odom_rate_hz=50.0, clock_rate_hz=100.0, camera=robot.camera is not None,
                        camera_rate_hz=cam.rate_hz, camera_width=cam.width, camera_height=cam.height,
                        depth_encoding=cam.depth_encoding, lidar_3d=True, lidar_3d_rate_hz=lidar3d.rate_hz,
                        lidar_3d_columns=lidar3d.columns)
        base.update({k: v for k, v in self.sensors.model_dump().items() if v is not None})
        return ResolvedSensors(**base)

    def robot_for_run(self, robot: RobotConfig) -> RobotConfig:
        """`robot` with the run's sensor rates/resolutions applied (what the log's sensors really are)."""
        s = self.sensor_settings(robot)
        lidars = [l.model_copy(update={"rate_hz": s.scan_rate_hz}) for l in robot.lidars_2d]
        camera = None
        if s.camera:
            camera = (robot.camera or CameraConfig()).model_copy(update={
                "rate_hz": s.camera_rate_hz, "width": s.camera_width, "height": s.camera_height,
                "depth_encoding": s.depth_encoding})
        lidar_3d = None
        if s.lidar_3d:
            lidar_3d = (robot.lidar_3d or Lidar3DConfig()).model_copy(update={
                "rate_hz": s.lidar_3d_rate_hz, "columns": s.lidar_3d_columns})
        return robot.model_copy(update={"lidars_2d": lidars, "camera": camera, "lidar_3d": lidar_3d})
