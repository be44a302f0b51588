# Single-machine set-up: a Zenoh peer on loopback with multicast scouting off (used by `make demo`).
bus:
  mode: peer
  domain_id: 30
  listen: ["tcp/127.0.0.1:7447"]
  multicast_scouting: false
