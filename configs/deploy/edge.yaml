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
