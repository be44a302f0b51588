"""From a grounded goal to motion of the base: occupancy costmap, OMPL planner, trajectories, follower.

Modules are imported on use (OMPL and ruckig load only when planning or smoothing):
- `costmap`: occupancy grid -> free/occupied/unknown, distance to obstacles, footprint checks;
- `planner`: SE(2) planning with OMPL (RRT*, Informed RRT*, BIT*) over a costmap, goal fallback.
"""
