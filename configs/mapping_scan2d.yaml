# 2D-scan mapping preset: the AI Worker's two 270-degree planar lidars (/scan_left, /scan_right,
# 10 Hz, merged in base_link) + wheel odometry -> KISS-ICP in SE(2) -> GTSAM iSAM2 pose graph.
# Every key here equals the default in code (mapg_robot/config/mapping_odom.py, pose_graph.py);
# the file documents the measured choices. Use: `mapg map LOG -c configs/mapping_scan2d.yaml`.
#
# Measured on the simulated apartment (logs/default.mcap + seeds 1-3, 85-101 s each; front-end
# ATE RMSE, SE(3)-aligned; front-end time per log on a loaded 2-core machine):
# - kiss.voxel_size 0.15: ATE 0.75-0.93 cm, 1.4 s; 0.05: 0.77-0.92 cm but 3.6x slower;
#   0.2 (KISS-ICP's own max_range / 100): 0.84-0.94 cm, 0.8 s.
# - kiss.initial_threshold 0.5 / min_motion_th 0.01 instead of 2.0 / 0.1: with the wheel prior
#   the model deviation stays at millimetres, so KISS-ICP's defaults keep a 6 m correspondence
#   gate for the whole run (ATE 0.80-1.02 cm).
# - scan2d.deskew wheel (per-beam wheel poses) beats kiss (KISS-ICP's constant velocity over the
#   merged 150 ms sweep of both lidars: ATE 1.1-1.4 cm) and none (6-14 cm: turns distort scans).
# - scan2d.slab_half_height 0 (points stay planar): a +-0.1 m slab gives the same ATE at 2x cost.
# - scan2d.use_motion_prior true: without it ATE 0.84-1.10 cm here, and start-stop in-place
#   turns lose track (tests/test_map_scan2d.py: 50 deg off vs 0.01 deg with the prior).
# - The simulator publishes LaserScan.time_increment = scan_time / beams (185 us), but it casts
#   beams 139 us apart (a 270-degree head turning once per scan_time). Setting
#   scan2d.time_increment_s: 0.000139154 halves the front-end error (ATE ~0.45 cm). On a real
#   robot leave it null (trust the driver).
#
# Intel Research Lab (CARMEN, converted with `mapg convert`): one 180-degree /scan at ~5 Hz in
# frame `laser` (from /tf_static), very poor wheel odometry. Override:
#   mapping:
#     odom:
#       scan2d: {topics: [/scan], rate_hz: 5.0}
#     pose_graph:
#       noise: {wheel_xy_per_m: 0.1, wheel_yaw_per_m: 0.1, wheel_yaw_per_rad: 0.2}
# Measured with it: 13,631 scans, 719 m of path, 1,496 keyframes, 589 loop closures accepted and
# 685 rejected (679 on ICP fitness), 2 FPFH+RANSAC runs; CPU 16 s front end + 11 s graph and
# closures for the 2,691 s log. With the default wheel noise the map is as consistent
# (568 accepted / 751 rejected).
mapping:
  odom:
    frontend: scan2d
    kiss:
      voxel_size: 0.15
      max_range: 20.0
      min_range: 0.3
      deskew: false              # KISS-ICP's own deskew; scan2d.deskew picks the method
      max_points_per_voxel: 10
      initial_threshold: 0.5
      min_motion_th: 0.01
      max_num_iterations: 500
      convergence_criterion: 0.0001
      max_num_threads: 1
    scan2d:
      topics: []                 # empty = robot.lidars_2d (/scan_left, /scan_right)
      odom_topic: null           # null = robot.topics.odom (/odom)
      tf_static_topic: null      # null = robot.topics.tf_static
      rate_hz: 10.0
      pair_tolerance_s: null     # null = half a period (+1 ms): the two lidars are 50 ms apart
      time_increment_s: null
      deskew: wheel
      use_motion_prior: true
      slab_half_height: 0.0
      min_points: 40
      points_voxel: 0.05
      odom_wait_s: 0.3
      sigma_xy: 0.004            # per-step front-end error measured: 3.5-4 mm, 1.1-1.5 mrad
      sigma_yaw: 0.002
      max_prior_deviation_m: 0.25
      max_prior_deviation_rad: 0.15
      wheel_sigma_per_m: 0.02
      wheel_sigma_yaw_per_rad: 0.02
  pose_graph:
    keyframes: {distance_m: 0.5, angle_deg: 20.0, max_interval_s: 0.0}
    noise:
      frontend_xy_floor: 0.005
      frontend_xy_per_m: 0.005
      frontend_yaw_floor: 0.002
      frontend_yaw_per_m: 0.002
      frontend_yaw_per_rad: 0.005
      wheel_xy_floor: 0.002
      wheel_xy_per_m: 0.04
      wheel_yaw_floor: 0.001
      wheel_yaw_per_m: 0.03
      wheel_yaw_per_rad: 0.04
      use_wheel_factors: true
    loop_closure:
      search_radius_m: 3.0
      search_radius_per_m: 0.03
      exclude_recent_keyframes: 15
      exclude_recent_s: 20.0
      min_travel_m: 5.0
      max_candidates: 3
      max_descriptor_distance: 0.5
      min_fitness: 0.5
      max_rmse_m: 0.05
      expected_drift_per_m: 0.01
      global_if_prior_worse_m: 0.3
      max_correction_m: 0.3
      max_correction_per_m: 0.05
      huber_k: 1.345
