"""The hardware stand-in: a seeded apartment, a scripted route and the robot's sensors, recorded as
ROS 2 MCAP logs with a ground-truth sidecar (design.md section 6).

Public API:

- `simulate(cfg, robot, out, progress=None) -> SimResult`  (mapg_robot.sim.record)
- `plan(cfg, robot) -> SimPlan`: world, route and trajectory without sensors or files
- `build_world(seed) -> World`, `plan_route(world) -> Route`, `build_trajectory(route, yaw0, motion)`
- `CATALOG`: the object categories (labels, synonyms, sizes, rooms, colours, fronts)
- `LiveSim(cfg, robot, bus)` (mapg_robot.sim.live): the robot live on the Zenoh bus (`mapg sim --live`),
  Twist in, the same sensors out, base kinematics in `base_kinematics`

Pipeline: layout -> placement -> world (occupancy) -> route -> motion -> scene (open3d
RaycastingScene) -> sensors (lidar, camera, detector, odometry) -> record (+ gt).
Nothing here reads the clock or a global RNG: the same config gives the same bytes.
"""

from mapg_robot.sim.catalog import CATALOG
from mapg_robot.sim.motion import Trajectory, build_trajectory
from mapg_robot.sim.record import SimPlan, SimResult, plan, simulate
from mapg_robot.sim.route import Route, plan_route
from mapg_robot.sim.world import World, build_world

__all__ = ["CATALOG", "Route", "SimPlan", "SimResult", "Trajectory", "World", "build_trajectory", "build_world",
           "plan", "plan_route", "simulate"]
