# Split deployment, the EDGE host (README "Deployment"): mapping, grounding and planner, clients of a router of
# their own on this host, which connects to the robot's router over Wi-Fi. Per process (192.168.1.10 = the robot):
#   mapg bus router -c configs/deploy/edge.yaml --listen tcp/127.0.0.1:7448 --connect tcp/192.168.1.10:7447
#     (both routers announce a 2 s lease, Zenoh's own is 10 s: a Wi-Fi outage of seconds closes their transport and
#     they reconnect ~0.3 s after the link is back; --lease-ms / --keep-alive / --retry-* change it, the same on both)
#   MAPG_BUS__CONNECT='["tcp/127.0.0.1:7448"]' mapg node republish -c configs/deploy/edge.yaml
#   MAPG_BUS__CONNECT='["tcp/127.0.0.1:7448"]' mapg run -c configs/deploy/edge.yaml \
#     --nodes mapping,grounding,planner
# `mapg` sets OMP_WAIT_POLICY=PASSIVE unless you set it (cli/main.py): OpenMP threads sleep between parallel regions; spinning, the mapping worker's threads
# took the cores from the process's publishing threads and map -> odom / the pose left the edge up to 1.2 s
# apart on a loaded host (traced at the edge, before the link), stopping the robot for stale localisation.
# The control node never runs here: it stays on the robot (configs/deploy/robot.yaml).
# The camera arrives compressed (`mapg node compress` on the robot); `mapg node republish` turns it back into
# raw Images on /edge/<topic>, which the mapping node reads (robot.camera below). The edge's router keeps those
# raw Images on this host: with the edge's processes as clients of the robot's router (`--robot HOST` instead of
# MAPG_BUS__CONNECT) they would go up the link to the robot's router and back. Run this way (bench/deploy_edge.py,
# tests/test_deploy_netns_edge.py, `mapg bench deploy --edge live`) the link carries ~0.8 Mbit/s at the default
# profile and the map frame is the robot's start pose (mapping.start_pose is not set here).
# Secure site: add the bus.security section of configs/secure_site.yaml with node.pem / node.key, for the edge's
# router too (listen tls/127.0.0.1:7448, connect tls/ROBOT:7447; tests/test_secure_deploy_edge.py).
bus:
  mode: client
  domain_id: 30
  robot: null              # --robot HOST / MAPG_ROBOT=HOST
  robot_port: 7447
  listen: []
  connect: []
  multicast_scouting: false
planner_node:
  # After a link outage the newest pose here can be seconds old while the base stands elsewhere (seen under
  # TLS: 8 s): a plan never starts from a pose older than 0.5 s by its header stamp; a goal waits up to
  # 1 s for a fresh one, else it is refused in one sentence (status stale_pose).
  pose_time: header
  max_pose_age_s: 0.5
  pose_wait_s: 1.0
robot:
  camera:                  # the republished raw camera (compress.edge_prefix + the robot's topics)
    rgb_topic: /edge/zed/zed_node/rgb/image_rect_color
    depth_topic: /edge/zed/zed_node/depth/depth_registered
compress:                  # as on the robot (configs/deploy/robot.yaml): what crosses and how it is coded
  colour_topics: [/zed/zed_node/rgb/image_rect_color]
  depth_topics: [/zed/zed_node/depth/depth_registered]
  jpeg_quality: 90
  jpeg_chroma: "444"
  depth_format: compressedDepth
  decimate:
    /zed/zed_node/rgb/image_rect_color: 3
    /zed/zed_node/depth/depth_registered: 3
  edge_prefix: /edge
