"""The bench's operator (bench/tour.py): teleop on the true pose puts the simulated robot at a pose.

The `tour` protocol of `mapg bench motion` relies on it to bring the robot to each query's start
pose; here it drives the live simulator (its own process as in the bench, GT map nodes, real Zenoh
loopback) from the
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
    with ClosedLoop(cfg, seed=7, localisation="gt", gt_dir=tmp_path, control_process=False, domain_id=61) as loop:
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


def _fake_operator(monkeypatch, clock: list, status, publish):
    """An Operator on a fake clock (`clock[0]`, moved by its sleeps and by `status`) whose simulator is
    `status()` and whose teleop goes to `publish(twist_msg)`: no sleeps, no simulator."""
    from mapg_robot.bench import tour

    class Loop:
        sim = type("S", (), {"status": staticmethod(status)})()
        teleop_pub = type("P", (), {"publish": staticmethod(publish)})()

        def wait_rest(self, _t):
            return True

    monkeypatch.setattr(tour.time, "monotonic", lambda: clock[0])
    monkeypatch.setattr(tour.time, "sleep", lambda s: clock.__setitem__(0, clock[0] + s))
    op = tour.Operator.__new__(tour.Operator)
    op.loop, op.driven_m = Loop(), 0.0
    return op


def _straight(length_m: float = 2.0):
    import numpy as np

    return np.column_stack([np.linspace(0.0, length_m, 101), np.zeros(101)])


def test_a_starved_operator_loop_slows_the_robot_to_a_few_centimetres_per_look(monkeypatch):
    """The operator looks at the pose every 0.25 s (its 20 Hz loop starved on a loaded machine): it
    drives at most STEP_M between two looks, not 0.5 m/s blind (which pushed the robot into furniture).
    A fake clock and a fake base that integrates the last Twist: no sleeps, no simulator."""
    from mapg_robot.bench import tour

    clock = [0.0]
    state = {"pose": [0.0, 0.0, 0.0], "twist": (0.0, 0.0, 0.0), "speeds": []}

    def status():
        clock[0] += 0.25  # each look at the robot takes a quarter second
        x, y, yaw = state["pose"]
        vx, vy, wz = state["twist"]
        c, s = math.cos(yaw), math.sin(yaw)
        state["pose"] = [x + 0.25 * (c * vx - s * vy), y + 0.25 * (s * vx + c * vy), yaw + 0.25 * wz]
        return {"pose": list(state["pose"]), "velocity": [0.0, 0.0, 0.0], "collisions": 0}

    def publish(msg):
        state["twist"] = (msg.linear.x, msg.linear.y, msg.angular.z)
        state["speeds"].append(math.hypot(msg.linear.x, msg.linear.y))

    _fake_operator(monkeypatch, clock, status, publish).follow(_straight(), timeout_s=600.0)
    cruise = state["speeds"][10:-10]
    assert max(cruise) <= tour.STEP_M / 0.2 + 1e-6, max(cruise)  # ~0.16 m/s at 0.25 s per look (was 0.5)
    assert math.hypot(state["pose"][0] - 2.0, state["pose"][1]) < 0.1


def test_a_start_pose_in_a_pocket_narrower_than_the_footprint_plus_margin_is_not_reachable():
    """World 102 has a pocket at (7.58, 9.57) whose way in clears the footprint by 0 cm (found by the
    closed-loop benchmark: the operator never got there, every run). The operator's planner says it
    cannot be reached, a place in the open hallway near the start can, and the benchmark's query pick
    leaves that query out and names it."""
    import numpy as np

    from mapg_robot.bench.motion_queries import pick_queries
    from mapg_robot.bench.tour import operator_planner
    from mapg_robot.sim.world import build_world

    world = build_world(102)
    planner = operator_planner(world, 0.44)
    assert not planner.reaches(np.array([7.58, 9.57]))
    assert planner.reaches(np.array(world.start_xy_yaw[:2]) + [0.5, 0.0])
    queries, skipped = pick_queries((100, 101, 102), 20)
    assert skipped == ["s102-metric_direction-000"] and len(queries) == 20
    planners = {s: operator_planner(build_world(s)) for s in (100, 101, 102)}
    assert all(planners[q.seed].reaches(np.asarray(q.robot_pose[:2])) for q in queries)


def test_the_reference_nav_pose_follows_the_robots_narrow_passage_rule():
    """World 101: the spot 0.5 m on the WC's own left lies in the bathroom, which only the narrow margin
    (footprint + 0.03 m) reaches; the full margin's pose is 1.42 m away in the hall. The TSR's reference
    is where the robot's own rule would stand (0.23 m from the goal); the query set keeps its own."""
    from types import SimpleNamespace

    import numpy as np

    from mapg_robot.bench.grounding.generate import load_scenes
    from mapg_robot.bench.motion_queries import reference_nav_pose

    scene = load_scenes([101])[0]
    goal, start = [2.395, 1.4956, 0.41], [1.68, 4.278, -0.979]
    wide = scene.nav_pose(np.array(goal), np.array(start[:2]))
    q = SimpleNamespace(goal=goal, robot_pose=start, nav_pose=[round(float(v), 4) for v in wide])
    ref = reference_nav_pose(scene, q)
    assert math.hypot(wide[0] - goal[0], wide[1] - goal[1]) > 1.2
    assert math.hypot(ref[0] - goal[0], ref[1] - goal[1]) < 0.3 and ref != q.nav_pose
    assert reference_nav_pose(None, q) == q.nav_pose  # without the GT scene: the query's own
    open_q = SimpleNamespace(goal=[1.68, 4.0, 0.0], robot_pose=start, nav_pose=None)
    assert reference_nav_pose(scene, open_q)[:2] == [1.68, 4.0]  # a free goal in the hall: the goal itself


def test_a_robot_that_bumps_into_something_backs_off_and_goes_on(monkeypatch):
    """The simulator stops motion into an obstacle: an operator pressing on along its path would hold
    the robot there until the stretch times out (a starved loop ran the robot into a bookshelf, 41
    collisions in 240 s). Here a fake base is blocked at x = 0.8 until it has backed off 2 cm (the
    obstacle is then off the path, as after a late correction); the operator backs off once,
    slows down and arrives. Fake clock and base as above."""
    clock = [0.0]
    state = {"pose": [0.0, 0.0, 0.0], "twist": (0.0, 0.0, 0.0), "collisions": 0, "blocked": True, "backs": 0}

    def status():
        clock[0] += 0.05
        x, y, yaw = state["pose"]
        vx, vy, wz = state["twist"]
        nx, ny = x + 0.05 * vx, y + 0.05 * vy  # yaw stays 0 along this path
        if state["blocked"] and nx > 0.8:  # the obstacle: motion into it stops there
            nx, state["collisions"] = 0.8, 1
        if state["collisions"] and nx < 0.78:  # backed off: the way on is clear
            state["blocked"] = False
        state["pose"] = [nx, ny, yaw + 0.05 * wz]
        return {"pose": list(state["pose"]), "velocity": [0.0, 0.0, 0.0], "collisions": state["collisions"]}

    def publish(msg):
        state["twist"] = (msg.linear.x, msg.linear.y, msg.angular.z)
        state["backs"] += int(msg.linear.x < -0.05)

    _fake_operator(monkeypatch, clock, status, publish).follow(_straight(), timeout_s=600.0)
    assert state["collisions"] == 1 and state["backs"] > 0
    assert math.hypot(state["pose"][0] - 2.0, state["pose"][1]) < 0.1
