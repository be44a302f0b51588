"""The bench's operator (bench/tour.py): teleop on the true pose puts the simulated robot at a pose.

The `tour` protocol of `mapg bench motion` relies on it to bring the robot to each query's start
pose; here it drives the live simulator (in-process, GT map nodes, real Zenoh loopback) from the
start into another room through a doorway and must stop within 1 cm / 1 deg, without touching
anything.
"""

from __future__ import annotations

import math


def test_the_operator_places_the_robot_in_another_room(tmp_path):
    from mapg_robot.bench.closed_loop import ClosedLoop
    from mapg_robot.bench.tour import Operator
    from mapg_robot.config.app import load_config
    from mapg_robot.sim.route import plan_route
    from mapg_robot.sim.world import build_world

    cfg = load_config(None, environ={})
    world = build_world(7)
    name, target_xy = next((n, xy) for n, xy in plan_route(world).waypoints if n == "office_1")
    target = (target_xy[0], target_xy[1], 1.0)
    with ClosedLoop(cfg, seed=7, localisation="gt", gt_dir=tmp_path, sim_process=False, control_process=False,
                    domain_id=61) as loop:
        op = Operator(loop, world)
        before = loop.sim.status()
        op.place(target)
        st = loop.sim.status()
    x, y, yaw = st["pose"]
    print(f"\nplaced in {name}: error {100 * math.hypot(x - target[0], y - target[1]):.1f} cm, "
          f"{math.degrees(abs(math.remainder(yaw - target[2], 2 * math.pi))):.2f} deg, driven {op.driven_m:.1f} m")
    assert math.hypot(x - target[0], y - target[1]) <= 0.01
    assert abs(math.remainder(yaw - target[2], 2 * math.pi)) <= math.radians(1.0)
    assert op.driven_m > 2.0 and st["collisions"] == before["collisions"]
