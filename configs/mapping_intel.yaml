# Intel Research Lab (CARMEN log converted with `mapg convert`): one 180-degree /scan at ~5 Hz in
# frame `laser` (from the log's /tf_static), poor wheel odometry.
#   mapg convert ../shared/data/radish/intel.clf.bz2 cache/logs/intel.mcap
#   mapg map cache/logs/intel.mcap --out maps/intel                 # no preset needed any more
#   mapg map cache/logs/intel.mcap --out maps/intel -c configs/mapping_intel.yaml
# Without -c, `mapg map` picks /scan and its rate from the log (mapping/autoconfig/) and the pose
# graph estimates the wheels' noise from the data (1.8x / 1.9x the default model on this log,
# mapping/wheel_noise.py). This file pins what that gives, as an override for reproducible runs.
robot:
  id: ai_worker            # calibration is only a fallback: the log's /tf_static has base_link -> laser
  camera: null
mapping:
  odom:
    scan2d: {topics: [/scan], rate_hz: 5.0}
  pose_graph:
    noise: {wheel_xy_per_m: 0.1, wheel_yaw_per_m: 0.1, wheel_yaw_per_rad: 0.2}
