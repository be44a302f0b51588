# Split deployment, the OPERATOR host (README "Deployment"): a console, a client of the robot's router:
#   mapg console -c configs/deploy/operator.yaml --robot 192.168.1.10          # or --web
# Secure site: add the bus.security section of configs/secure_site.yaml with console.pem / console.key
# (the role ACL lets a console command, stop, cancel and teleop (control_node.teleop_topic, which the control node
# drives through its collision monitor), and read everything but /cmd_vel).
bus:
  mode: client
  domain_id: 30
  robot: null              # --robot HOST / MAPG_ROBOT=HOST
  robot_port: 7447
  listen: []
  connect: []
  multicast_scouting: false
