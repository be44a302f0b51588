"""End-to-end test (b), issue 5 item 6: the closed loop in simulation over real Zenoh loopback.

`LiveSim` (seed 7, the default log's world) on one Zenoh session; mapping, grounding, planner and
control nodes (`nodes/runtime.Runtime`) on a second one connected to it. The robot is teleoperated
a little along the hallway so the live map covers its start area, then ONE typed command goes
out on the command topic. Checked against the simulator's ground truth: the robot ends within
0.25 m of the grounded nav pose, the nav pose is where the command says in the world (1 m to the
left of the true bicycle, as the robot saw it), no collision, and the last /cmd_vel is zero.
"""

from __future__ import annotations

import math

import pytest

from mapg_robot.bench.closed_loop import ClosedLoop

SUCCESS_M = 0.25
COMMAND = "go 1 meter to the left of the bicycle"
BICYCLE_GT = "bicycle_1"


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    from mapg_robot.config.app import load_config

    cfg = load_config(None)
    # CI runs on a shared 2-core box: the pose staleness limit gets headroom here (the mapping node
    # shares its process with the others; 0.3 s trips under a load average > 10); its behaviour is
    # unit-tested with the follower. The control node runs in its own process (ClosedLoop, as `mapg
    # run`) with the default deadline policy: late ticks are counted and re-timed, not cancelled.
    # The sim base still stops itself after 0.5 s without Twist.
    cfg = cfg.model_copy(update={"control": cfg.control.model_copy(update={"stale_after_s": 0.6})})
    with ClosedLoop(cfg, seed=7, gt_dir=tmp_path_factory.mktemp("gt"), domain_id=58) as cl:
        cl.drive([((0.4, 0.0, 0.0), 4.0), ((0.0, 0.0, 0.8), 4.0)])  # ~1.3 m down the hallway, look around
        yield cl


def test_a_typed_command_drives_the_simulated_robot_to_the_grounded_pose(loop):
    doc = loop.sim.scene_graph()
    bike = next(o for o in doc["objects"] if o["id"] == BICYCLE_GT)
    before = loop.gt_pose_map()
    res = loop.command(COMMAND, timeout_s=20.0)
    assert res["status"] == "grounded" and res["will_move"], res["message"]
    run = loop.wait_arrival(res, timeout_s=60.0)
    print(f"\nclosed loop: {run.status}, error {run.position_error_m}, {run.collisions} collisions, "
          f"driven {run.path_length_m:.2f} m in {run.duration_s:.1f} s, nav {run.nav_pose_map}, end {run.final_pose_map}")
    assert run.status == "arrived", run.message
    assert run.trajectories and all(p["status"] in ("planned", "fallback") for p in run.plan_results)
    # the goal is where the command says in the world: ~1 m from the true bicycle's centre
    # (left as seen from the robot: on the far side of the hallway's axis from the robot's view)
    nav_world = loop_to_world(loop, run.nav_pose_map)
    d_bike = math.hypot(nav_world[0] - bike["center"][0], nav_world[1] - bike["center"][1])
    assert 0.6 < d_bike < 1.6, (nav_world, bike["center"])
    assert math.hypot(run.final_pose_map[0] - before[0], run.final_pose_map[1] - before[1]) > 1.0  # it did drive
    assert run.position_error_m is not None and run.position_error_m <= SUCCESS_M, run
    assert run.collisions == 0
    # the path passes the bicycle's handlebar (1 m up, over the 2D lidar's plane): the depth camera's
    # obstacle layer puts it in the map, so the trajectory keeps clear of it in the true world too
    # (without the layer it came to -5 mm and the robot caught on it in one CI run)
    assert true_clearance_beyond_footprint(loop, run.trajectories[0]) > 0.05
    assert run.cmd_vel_zero_at_end, run.cmd_vel_last
    assert loop.sim.status()["speed"] < 1e-3


def true_clearance_beyond_footprint(loop: ClosedLoop, traj) -> float:
    """Smallest distance (m) beyond the footprint from the trajectory's poses to the simulator's
    true obstacles (walls, every object part at any height)."""
    import numpy as np

    from mapg_robot.sim.base_kinematics import Obstacles
    from mapg_robot.sim.world import build_world, obstacle_polygons

    world = build_world(7)
    obstacles = Obstacles(obstacle_polygons(world.layout, world.objects))
    pts = [loop_to_world(loop, (p.transforms[0].translation.x, p.transforms[0].translation.y, 0.0)) for p in traj.points]
    return min(obstacles.clearance(np.array(p[:2])) for p in pts) - loop.cfg.robot.base.footprint_radius


def loop_to_world(loop: ClosedLoop, pose_map):
    from mapg_robot.bench.closed_loop import se2_compose, se2_inverse

    return se2_compose(se2_inverse(loop.T_map_world), pose_map)


def test_limit_violations_name_exactly_the_limits_exceeded():
    import numpy as np

    from mapg_robot.bench.motion import limit_violations
    from mapg_robot.config.robot import BaseConfig

    base = BaseConfig()  # 1.5 m/s, 0.5 m/s^2, 1.0 m/s^3; 1.7 rad/s, 1.5 rad/s^2, 3.0 rad/s^3
    t = np.arange(11) * 0.01
    vel, acc = np.zeros((11, 3)), np.zeros((11, 3))
    vel[:, 0], vel[:, 1] = 0.9, 1.2  # |v| = 1.5: at the limit, not over
    assert limit_violations(t, vel, acc, base) == []
    vel[5, 2], acc[6, 0] = 1.71, 0.4  # yaw rate over; 0.4 m/s^2 in 10 ms = 40 m/s^3 of jerk
    assert limit_violations(t, vel, acc, base) == ["yaw_rate", "jerk"]


def test_the_live_map_is_saved_as_a_nav2_map(loop, tmp_path):
    """`mapg bench motion` keeps each tour's live map next to its report (bench.motion.save_live_map)."""
    from mapg_robot.bench.motion import save_live_map
    from mapg_robot.mapping.occupancy import load_map

    save_live_map(loop, tmp_path / "s7")
    view = load_map(tmp_path / "s7.yaml")
    assert abs(view.resolution - 0.05) < 1e-6 and (view.grid == 0).sum() * 0.05**2 > 5.0 and (view.grid == 100).any()
