# Split deployment, the EDGE host (README "Deployment"): mapping, grounding and planner, clients of the
# robot's router over Wi-Fi (--robot HOST or MAPG_ROBOT=HOST -> tcp/HOST:7447):
#   mapg run -c configs/deploy/edge.yaml --robot 192.168.1.10 --nodes mapping,grounding,planner
# The control node never runs here: it stays on the robot (configs/deploy/robot.yaml).
# Secure site: add the bus.security section of configs/secure_site.yaml with node.pem / node.key.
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
