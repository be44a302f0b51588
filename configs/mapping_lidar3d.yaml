# 3D-lidar mapping preset: a 16-ring lidar (16 x 1024, 10 Hz, per-point time) indoors, with wheel
# odometry as KISS-ICP's motion prior. Use: `mapg map LOG -c configs/mapping_lidar3d.yaml`.
# Defaults in code (mapg_robot/config/mapping_sensors.py) are KISS-ICP's own (voxel = max_range
# / 100 = 1 m, max_range 100 m, 20 points per voxel), made for 64-beam lidars outdoors.
#
# Front-end ATE RMSE / RPE (1 m, translation) on the simulated apartment, full-profile logs
# (`mapg sim --profile full`), SE(3)-aligned with evo; wheel odometry alone for reference:
#                               seed 7 (85 s)            seed 3 (93 s)
#   wheel odometry              14.2 cm / 0.53 cm        35.2 cm / 1.45 cm
#   KISS-ICP defaults, no prior 15.1 cm / 24.5 cm        17.5 cm / 28.1 cm
#   KISS-ICP defaults + wheel    7.7 cm /  8.5 cm        11.2 cm / 11.9 cm
#   voxel 0.2, range 20, no prior 4.3 cm / 3.3 cm         5.0 cm /  3.9 cm
#   voxel 0.2, range 20 + wheel  4.0 cm /  2.9 cm         3.8 cm /  2.8 cm
#   this preset (+ 5 pts/voxel, planar, floor/ceiling cropped)
#                                3.1 cm /  1.9 cm         2.1 cm /  1.4 cm
#   this preset, no wheel prior  3.4 cm /  1.9 cm         2.3 cm /  2.3 cm
#   this preset, deskew off      3.5 cm /  5.1 cm         4.5 cm /  4.2 cm
# Front end 16-19 ms per sweep + ~3 ms PointCloud2 decode; read + decode + front end on the
# 30 s log: 4.1x real time (2 cores). KISS-ICP defaults: 5 ms (1 m voxels).
# - max_points_per_voxel 5 (2 is as good): 16 sparse rings make point-to-point correspondences
#   ring-biased; fewer points per voxel keep the map from over-weighting old rings. 20: +0.5 cm.
# - crop_z_base: floor and ceiling rings bias point-to-point ICP along the motion (a synthetic
#   room: 2.0 cm -> 0.4-1.0 cm over 0.7 m, tests/test_map_lidar3d.py; seed 3 2.7 -> 2.1 cm,
#   seed 7 unchanged); keep the slab below your
#   ceiling (the simulated one is at 2.5 m). It leaves z, roll and pitch unobserved, hence planar.
# - correction_gain < 1 (a complementary filter toward the wheels) changes ATE by < 0.3 cm here.
# - deskew on: the registered pose is at the sweep's LAST point (KISS-ICP 1.3), so each
#   OdometryStep is stamped at header stamp + max(point time).
# - pose_graph.noise.frontend_refine: each keyframe's front-end factor is the two keyframe clouds
#   registered directly (point-to-line on the xy projection, from KISS-ICP's motion): KISS-ICP's
#   keyframe-to-keyframe motion on these 16 rings is ~10 mm / 2.7 mrad off (rms, seed 7), the direct
#   registration 2.3 mm / 1.2 mrad; its sigma is its fit's plus the floor (not KISS-ICP's per-step
#   sigma_xyz_yaw below, which is about the chained motion). Keyframe ATE with closures: README.
# Other lidars by configuration only: Ouster (`t`, uint32 ns) and Velodyne (`time`, float32 s)
# are found by time_field: auto; Hesai/Robosense (`timestamp`, float64 absolute s) and Livox
# (`timestamp`, float64 absolute ns) too; Livox CustomMsg-style `offset_time` needs
# time_field: offset_time, time_unit: ns. The mount comes from /tf_static or calibration.
# - maps.objects.min_observations 4 (default 2, made for the default log's 2 Hz detections): the
#   full-rate camera gives 15 Hz detections, so a detector false positive is seen twice far more
#   often. Lidar3d runs, seeds 7/1/2/3: object precision 0.88/0.84/0.79/0.88 -> 1.00/0.98/1.00/1.00
#   with recall unchanged (0.96/0.94/0.90/0.98); with 3: 0.96/0.98/0.94/0.98. On the 2 Hz default log 4
#   would drop a real object (recall 0.94 -> 0.92), so the default stays 2.
mapping:
  odom:
    frontend: lidar3d
  pose_graph:
    noise: {frontend_refine: true}
  maps:
    objects: {min_observations: 4}
  sensors:
    lidar3d:
      time_field: auto
      time_unit: auto
      time_reference: auto
      use_wheel_prior: true
      correction_gain: 1.0
      max_prior_deviation_m: null
      max_prior_deviation_deg: null
      planar: true
      crop_z_base: [0.15, 2.35]
      min_points: 100
      sigma_xyz_yaw: [0.01, 0.01, 0.01, 0.003]
      sigma_fallback_xyz_yaw: [0.05, 0.05, 0.05, 0.02]
      kiss:
        voxel_size: 0.2
        max_range: 20.0
        min_range: 0.3
        deskew: true
        max_points_per_voxel: 5
        initial_threshold: 2.0
        min_motion_th: 0.1
        max_num_iterations: 500
        convergence_criterion: 0.0001
        max_num_threads: 0
