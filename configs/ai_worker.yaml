# ROBOTIS AI Worker (ROS 2 Jazzy, rmw_zenoh, ROS_DOMAIN_ID 30).
# Defaults for every key live in mapg_robot/config/; `mapg config dump --config configs/ai_worker.yaml`
# prints the resolved result. Extrinsics are in calibration/ai_worker.yaml.
robot:
  id: ai_worker
  base:
    kind: swerve            # three-module swerve drive, holonomic
    footprint_radius: 0.44  # Nav2 footprint (m)
    linear:  {velocity: 1.5, acceleration: 0.5, jerk: 1.0}   # x/y: m/s, m/s^2, m/s^3
    angular: {velocity: 1.7, acceleration: 1.5, jerk: 3.0}   # z: rad/s, rad/s^2, rad/s^3
    cmd_vel_topic: /cmd_vel  # geometry_msgs/Twist ...
    cmd_vel_type: Twist      # ... or TwistStamped (Nav2's default on Jazzy); what we receive may be either
    cmd_timeout_s: 0.5       # the base stops 0.5-1.0 s after the last Twist
  topics:
    odom: /odom
    tf: /tf
    tf_static: /tf_static
    scan: /scan
    scan_cloud: /scan_cloud
    detections: /detections
  lidars_2d:
    - {topic: /scan_left, frame_id: lidar_l_link, fov_deg: 270.0, beams: 540, rate_hz: 10.0, range_max: 20.0}
    - {topic: /scan_right, frame_id: lidar_r_link, fov_deg: 270.0, beams: 540, rate_hz: 10.0, range_max: 20.0}
  camera:
    rgb_topic: /zed/zed_node/rgb/image_rect_color
    depth_topic: /zed/zed_node/depth/depth_registered
    info_topic: /zed/zed_node/rgb/camera_info
    frame_id: zed_left_camera_optical_frame
    width: 640
    height: 360
    hfov_deg: 102.0
    rate_hz: 15.0
    depth_encoding: 32FC1
# The robot's rmw_zenoh router (rmw_zenohd listens on tcp/[::]:7447), given once on the command line:
#   mapg run -c configs/ai_worker.yaml --robot 192.168.1.10      (or MAPG_ROBOT=192.168.1.10)
# For TLS, passwords and the role ACL see configs/secure_site.yaml (README "Bus security").
# Client mode: everything goes through that router. Its stock config has multicast scouting off and
# does not broker between peers (peers_failover_brokering: false), and the robot's nodes listen on
# localhost only, so a peer on another machine would find nobody; a client is routed by the router.
bus:
  mode: client
  domain_id: 30
  robot: null              # --robot HOST / MAPG_ROBOT=HOST -> connect tcp/HOST:7447
  robot_port: 7447
  listen: []
  connect: []
  multicast_scouting: false  # the default: true discovers peers by UDP multicast (anyone on the LAN may answer)
  transient_local_topics: [/tf_static, /map]   # latched: late joiners get the last one
# Between the follower and /cmd_vel, independent of the map: stop / slow-down / approach zones filled by
# /scan_left, /scan_right and the head depth camera (defaults: mapg_robot/config/collision.py).
collision_monitor:
  enabled: true
  joint_states: "on"   # quoted (YAML reads a bare on as true); the head camera where /joint_states puts it (the robot's joint_state_broadcaster); none or stale: not used
# `mapg sim --live` as this robot: /joint_states comes from the head and lift as the robot's
# joint_state_broadcaster sends it (the head still at calibration/ai_worker.yaml's reference_joints),
# and /tf_static holds the URDF's fixed joints; the collision monitor above needs those joint states.
sim:
  head: {enabled: true, moving: false}
