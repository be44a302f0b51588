# Split deployment, the ROBOT host (README "Deployment"): its router, the base drivers (or `mapg sim --live`)
# and the control node with the collision monitor. Everything on this host is a client of the local router;
# the edge and the operator connect to the same router over Wi-Fi. Per host:
#   mapg bus router -c configs/deploy/robot.yaml --listen tcp/0.0.0.0:7447   # the rmw_zenohd role
#     (both routers announce a 2 s lease, Zenoh's own is 10 s: a Wi-Fi outage of seconds closes their transport and
#     they reconnect ~0.3 s after the link is back; --lease-ms / --keep-alive / --retry-* change it, the same on both)
#   mapg sim --live -c configs/deploy/robot.yaml                             # or the robot's own drivers
#   mapg node control -c configs/deploy/robot.yaml                           # follower + collision monitor
#   mapg node compress -c configs/deploy/robot.yaml                          # camera -> image_transport compressed
# Secure site: add the bus.security section of configs/secure_site.yaml (router: robot.pem, listen tls/;
# control node: control.pem; connect tls/127.0.0.1:7447). The robot section is the default (the AI Worker).
bus:
  mode: client
  domain_id: 30
  connect: ["tcp/127.0.0.1:7447"]   # the router on this host
  listen: []
  multicast_scouting: false
collision_monitor:
  enabled: true          # scans and the head depth camera, local to the robot: no link in the safety path
control_node:
  placement: process
  # A link outage cuts the edge's localisation (the mapping node's pose crosses the link): the pose goes
  # stale after control.stale_after_s (0.3 s, below robot.base.cmd_timeout_s 0.5 s) and the base stops.
  # An outage (0.5 s or more: the issue's shortest) does not resume the motion on its own: the operator sends
  # a new command. A shorter silence is no outage: a TCP retransmission on the lossy link, or the edge's
  # mapping process held up on a loaded host (both traced: bench/deploy_probe.py `gaps`, README Deployment);
  # the base still stops at 0.3 s, and when localisation comes back within 0.5 s of the newest pose before the
  # silence the control node asks the planner to replan the goal from the fresh pose. The window counts from
  # that pose, so a pose sent after an outage of 0.5 s or more (a one-way trip later at least) never replans.
  stale_replan_s: 0.5
  # The follower also composes the local /odom with the edge's map -> odom (nodes/odom_pose.py); an outage
  # must still stop the base after 0.3 s, so the correction may be no older than the pose limit itself.
  odom_tf_max_age_s: 0.3
  # Poses are timed by their header stamps (a live robot; the hosts' clocks synchronised by chrony / NTP):
  # poses queued during an outage that arrive seconds late read as stale by their stamps ('auto' would
  # time such a burst by its receipt instead).
  pose_time: header
compress:
  # The bandwidth budget of the Wi-Fi link (README "Deployment", `mapg bench bandwidth`): `mapg node compress`
  # sends the head camera as image_transport does (<topic>/compressed: JPEG; <topic>/compressedDepth: PNG with
  # compressed_depth_image_transport's header). Scans, odometry and TF cross untouched at full rate. The edge's
  # `mapg node republish` reads the same section (configs/deploy/edge.yaml): keep the two equal.
  colour_topics: [/zed/zed_node/rgb/image_rect_color]
  depth_topics: [/zed/zed_node/depth/depth_registered]
  jpeg_quality: 90
  jpeg_chroma: "444"
  depth_format: compressedDepth
  # The ZED at 640x360, 15 Hz is ~83 Mbit/s of RGB and ~111 Mbit/s of 32FC1 depth raw; compressed depth
  # alone would still fill most of a 20 Mbit/s link, so it crosses at 1 in 3 (5 Hz); colour 1 in 3 too.
  decimate:
    /zed/zed_node/rgb/image_rect_color: 3
    /zed/zed_node/depth/depth_registered: 3
