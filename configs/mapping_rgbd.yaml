# RGB-D mapping preset: the AI Worker's head camera (ZED Mini, depth registered to colour,
# zed_left_camera_optical_frame 1.45 m up, pitched 20 degrees down) + wheel odometry.
# Use: `mapg map LOG -c configs/mapping_rgbd.yaml`. Keys not set here keep the defaults in code
# (mapg_robot/config/mapping_sensors.py).
#
# Front-end ATE RMSE / RPE (1 m, translation), SE(3)-aligned with evo against the simulator's
# ground truth (interpolated at each step's stamp); front-end CPU per registered frame:
#                              default log        full profile, seed 7  full profile, seed 3
#                              2 Hz 160x90 16UC1  15 Hz 640x360 32FC1 used at 5 Hz (85 / 93 s)
#   wheel odometry alone       14.2 cm / 0.64 cm  14.2 cm / 0.53 cm     35.2 cm / 1.32 cm
#   open3d + wheel (preset)    11.2 cm / 4.1 cm   5.6 cm / 1.9 cm       3.8 cm / 0.96 cm
#                              31 ms              140 ms                131 ms
#   kiss + wheel                6.6 cm / 3.0 cm   6.8 cm / 3.4 cm      21.6 cm / 3.0 cm
#                              27 ms              27 ms                 28 ms
#   kiss, correction_gain 0.3   6.5 cm / 2.6 cm   8.1 cm / 3.0 cm      26.6 cm / 2.6 cm
#   open3d, correction_gain 0.5 10.0 cm / 2.0 cm  9.3 cm / 0.9 cm       -
#   either without the wheel prior: lost (ATE ~3 m) on the default log's 2 Hz frames
# Default by the numbers: open3d (2 of 3 logs, and by far on the full-rate camera this preset is
# for). On the default log, whose 160x90 16UC1 frames at 2 Hz leave the photometric term little to
# work with, kiss is better: `mapg map logs/default.mcap -c configs/mapping_rgbd.yaml` with
# MAPG_MAPPING__SENSORS__RGBD__METHOD=kiss gives 6.6 cm. Both run the default log at ~15x real
# time on their own (read + decode + front end, 2 cores); open3d on the full-rate log ~1.2x.
# - Depth registration is noisier than the simulated wheels over a few frames (RPE), better over
#   a room (ATE: it removes the wheels' 1.5 % scale and yaw-bias drift); the pose graph weighs
#   both. correction_gain < 1 keeps that share of each correction (a complementary filter).
# - min_interval_s 0.19 (5 Hz of a 15 Hz camera): kiss at 15 Hz drifts to 15-29 cm on seed 7,
#   open3d 30 s log 2.4 -> 1.7 cm; and a third of the CPU.
# - crop_z_base drops the floor (most of a downward-looking camera's pixels): it constrains no
#   planar motion but makes point-to-point ICP stick to the previous pose (4 s log: 4.7 -> 2.4 cm).
# - kiss.initial_threshold 0.1 with min_motion_th 5 (= a fixed 0.1 m correspondence threshold):
#   KISS-ICP's adaptive threshold grows to metres and the new image border then drags each
#   registration back.
# - degeneracy_threshold: a camera facing one blank wall: ICP slides along it; the along-wall
#   translation then comes from the wheels and the step has ok=False (tests/test_map_rgbd.py).
#   Open3D's own information matrix is the point-to-point one (isotropic in translation), so both
#   methods use the same normal-based check.
# - pose_graph.loop_closure.max_correction_per_m 0.01 (default 0.05): a closure's correction to the
#   odometry prior may be 0.3 m + 1 cm per metre of travel. With 5 cm/m, seed 3 accepted one wrong
#   closure (19-85: ICP slid 0.85 m along a wall, 0.03 deg off; its prior was 7 cm off) and ATE went
#   4.2 -> 7.4 cm; with 1 cm/m it is rejected and ATE is 1.7 cm. Seeds 7, 1, 2 keep exactly the
#   same closures (ATE 6.8, 5.4, 3.5 cm). `mapg bench mapping --frontends rgbd`, full-profile logs.
# - maps.objects.min_observations 4 (default 2, made for the default log's 2 Hz detections): the
#   full-rate camera gives 15 Hz detections, so a detector false positive is seen twice far more
#   often. Lidar3d runs, seeds 7/1/2/3: object precision 0.88/0.84/0.79/0.88 -> 1.00/0.98/1.00/1.00
#   with recall unchanged (0.96/0.94/0.90/0.98); with 3: 0.96/0.98/0.94/0.98. On the 2 Hz default log 4
#   would drop a real object (recall 0.94 -> 0.92), so the default stays 2.
mapping:
  odom:
    frontend: rgbd
  pose_graph:
    loop_closure:
      max_correction_per_m: 0.01
  maps:
    objects: {min_observations: 4}
  sensors:
    rgbd:
      method: open3d
      min_interval_s: 0.19
      use_color: true
      depth_min: 0.2
      depth_max: 6.0
      stride: null               # null = from target_points
      target_points: 4000
      use_wheel_prior: true
      correction_gain: 1.0
      max_prior_deviation_m: 0.15
      max_prior_deviation_deg: 8.0
      planar: true
      crop_z_base: [0.1, 2.35]
      min_points: 200
      degeneracy_threshold: 0.02
      normal_radius: 0.15
      sigma_xyz_yaw: [0.02, 0.02, 0.02, 0.01]
      sigma_fallback_xyz_yaw: [0.05, 0.05, 0.05, 0.03]
      kiss:
        voxel_size: 0.05
        max_range: 8.0
        min_range: 0.0
        deskew: false
        max_points_per_voxel: 3
        initial_threshold: 0.1
        min_motion_th: 5.0
        max_num_iterations: 30
        convergence_criterion: 0.001
        max_num_threads: 0
      open3d:
        image_scale: null        # null = decimate to ~320 px wide
        depth_diff_max: 0.07
        iterations_per_level: [30, 20, 10]
        keyframe_m: 0.15
        keyframe_deg: 8.0
