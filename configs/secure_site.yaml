# A site with bus security: every link mutual TLS with the site's CA, and the robot's router refusing
# anyone else (Zenoh's own TLS, usrpwd and access control; README "Bus security"). Set-up:
#   mapg bus gen-certs site --host ai-worker.local --host 192.168.1.10   # CA + robot/control/node/console
#   (router) MAPG_BUS__MODE=router MAPG_BUS__LISTEN='["tls/[::]:7447"]' \
#     MAPG_BUS__SECURITY__TLS__CERTIFICATE=site/robot.pem MAPG_BUS__SECURITY__TLS__PRIVATE_KEY=site/robot.key \
#     mapg bus zenoh-config -c configs/secure_site.yaml -o router.json5   # rmw_zenohd: ZENOH_ROUTER_CONFIG_URI=router.json5
#   mapg run -c configs/secure_site.yaml --robot 192.168.1.10            # connects tls/192.168.1.10:7447 as 'control'
#   MAPG_BUS__SECURITY__TLS__CERTIFICATE=site/console.pem MAPG_BUS__SECURITY__TLS__PRIVATE_KEY=site/console.key \
#     mapg console -c configs/secure_site.yaml --robot 192.168.1.10     # a console: commands, stop, cancel
# The robot section is the default one (the AI Worker's, as configs/ai_worker.yaml). Paths are relative to
# the working directory. Multicast scouting stays off; `multicast_scouting: true` turns it on (the
# links it finds are still TLS, but anyone on the LAN learns the locators).
bus:
  mode: client
  domain_id: 30
  robot: null              # --robot HOST / MAPG_ROBOT=HOST -> connect tls/HOST:7447 under the secure profile
  robot_port: 7447
  multicast_scouting: false
  security:
    profile: secure
    tls:
      root_ca_certificate: site/ca.pem
      certificate: site/control.pem     # this process's role: control (mapg run, mapg node control), node, console
      private_key: site/control.key
    # auth:                             # a second factor: Zenoh user/password (the router: dictionary_file)
    #   user: control
    #   password_file: site/control.password
