# ROBOTIS AI Worker: static extrinsics, T_parent_child (xyz in metres, roll/pitch/yaw in degrees,
# fixed-axis x-y-z order). Loaded through mapg_robot.calibration.load_calibration("ai_worker").
robot_id: ai_worker
frames:
  lidar_l_link:
    parent: base_link
    xyz: [-0.112, 0.240, 0.344]
    rpy_deg: [0.0, 0.0, 90.0]
  lidar_r_link:
    parent: base_link
    xyz: [-0.112, -0.240, 0.344]
    rpy_deg: [0.0, 0.0, -90.0]
  imu_link:
    parent: base_link
    xyz: [0.0, 0.0, 0.210]
    rpy_deg: [0.0, 0.0, 0.0]
  # Head camera (ZED Mini) on the head pan/tilt, looking slightly down.
  zed_camera_link:
    parent: base_link
    xyz: [0.150, 0.000, 1.450]
    rpy_deg: [0.0, 20.0, 0.0]
  # REP-103 optical frame: z forward, x right, y down.
  zed_left_camera_optical_frame:
    parent: zed_camera_link
    xyz: [0.0, 0.0315, 0.0]
    rpy_deg: [-90.0, 0.0, -90.0]
  # Optional 3D lidar used by the simulator's full-rate logs and by 3D-lidar robots.
  lidar_3d_link:
    parent: base_link
    xyz: [0.0, 0.0, 1.700]
    rpy_deg: [0.0, 0.0, 0.0]
