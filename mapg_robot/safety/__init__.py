"""The collision monitor's pure core (no I/O, no clock): zones around the base, the points that fill
them, and the command they let through. Nav2's collision_monitor is the reference.

- `shapes.Shape`: a polygon or a circle in a planar frame, vectorised point-in-shape tests;
- `points`: LaserScan ranges and depth images -> obstacle points in base_link;
- `approach`: the footprint projected along a constant body twist, time to the first contact;
- `monitor.CollisionMonitor`: one check = sources' latest points + the command -> limited command
  + an `Action` record (pass / slowdown / stop / approach, which zone and source, nearest point).

The bus side (subscriptions, decoding, the BaseDriver wrapper) is drivers/monitored_base.py.
"""
