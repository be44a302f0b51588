"""The control node's deadline and localisation policies, the follower's re-timing and the planner's
goal-occupied replacement (pure: nodes/control_policy.py, motion/follower.py, nodes/replan.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.nodes.control_policy import CANCEL, LATE, OK, DeadlinePolicy, LocalisationWatch


def _policy(**kw) -> DeadlinePolicy:
    return DeadlinePolicy(**{"period_s": 0.02, "late_s": 0.1, "hard_s": 0.4, "misses": 3, **kw})


def test_one_late_tick_is_counted_not_cancelled_and_a_sustained_miss_cancels():
    p = _policy()
    assert p.check(0.02, True) == OK and p.missed == 0
    assert p.check(0.15, True) == LATE and p.missed == 1 and p.consecutive == 1
    assert p.check(0.02, True) == OK and p.consecutive == 0  # on time again: the run is over
    assert [p.check(0.2, True) for _ in range(3)] == [LATE, LATE, CANCEL]
    assert "3 ticks in a row" in p.reason(0.2) and p.missed == 4 and p.max_gap_s == pytest.approx(0.2)


def test_a_gap_beyond_the_hard_limit_cancels_at_once():
    p = _policy()
    assert p.check(0.41, True) == CANCEL and "hard limit 400 ms" in p.reason(0.41)


def test_an_idle_loop_is_never_late():
    p = _policy()
    assert p.check(5.0, False) == OK and p.missed == 0 and p.max_gap_s == 0.0


def test_the_config_keeps_the_hard_limit_below_the_base_timeout():
    from mapg_robot.config.app import AppConfig

    with pytest.raises(ValueError, match="below robot.base.cmd_timeout_s"):
        AppConfig.model_validate({"control_node": {"deadline_hard_s": 0.6}})
    with pytest.raises(ValueError, match="deadline_s must be below deadline_hard_s"):
        AppConfig.model_validate({"control_node": {"deadline_s": 0.45}})


def _follower_on_a_line():
    from mapg_robot.config.robot import BaseConfig
    from mapg_robot.config.trajectory import ControlConfig
    from mapg_robot.motion.follower import Follower
    from mapg_robot.motion.trajectory import time_parameterize

    base = BaseConfig()
    traj = time_parameterize(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]]), base)
    return Follower(traj, ControlConfig(), base, start_s=0.0), traj


def _run(f, traj, t_end: float, t: float = 0.0, dt: float = 0.02) -> float:
    while t < t_end - 1e-9:  # the base is exactly on the reference
        t += dt
        ref, _, _ = traj.sample(min(t, traj.duration))
        f.step(t, (float(ref[0]), float(ref[1]), float(ref[2])), t)
    return t


def test_retime_holds_the_reference_and_the_command_does_not_jump():
    f, traj = _follower_on_a_line()
    t = _run(f, traj, 1.0)
    t_ref, v_before = f.t_ref_s, f.last_sent.vx
    late = 0.3  # the next tick comes 0.32 s later instead of 0.02 s
    ref, _, _ = traj.sample(t_ref)
    f.retime(late, (float(ref[0]), float(ref[1]), 0.0))  # the base stopped where it was
    cmd = f.step(t + late + 0.02, (float(ref[0]), float(ref[1]), 0.0), t + late + 0.02)
    assert f.t_ref_s == pytest.approx(t_ref + 0.02, abs=1e-9)  # one period on, not 0.32 s
    accel = f.base.linear.acceleration
    assert abs(cmd.vx - v_before) <= accel * 0.02 + 1e-9  # clamped with the nominal period
    f3, _ = _follower_on_a_line()  # a base that kept executing the last command: no artificial lag
    t3 = _run(f3, traj, 1.0)
    moved, _, _ = traj.sample(t_ref + late + 0.02)
    f3.retime(late, (float(moved[0]), float(moved[1]), 0.0))
    f3.step(t3 + late + 0.02, (float(moved[0]), float(moved[1]), 0.0), t3 + late + 0.02)
    assert f3.t_ref_s == pytest.approx(t_ref + late + 0.02, abs=0.04) and f3.error_xy_m < 0.02
    f2, _ = _follower_on_a_line()  # without re-timing the reference jumps by the whole gap
    t2 = _run(f2, traj, 1.0)
    f2.step(t2 + late + 0.02, (float(ref[0]), float(ref[1]), 0.0), t2 + late + 0.02)
    assert f2.t_ref_s == pytest.approx(t_ref + late + 0.02, abs=1e-9)


def test_localisation_jumps_are_flagged_beyond_what_the_base_can_drive():
    w = LocalisationWatch(0.3, 20.0, max_speed=1.5, max_yaw_rate=1.7)
    assert w.check(0.0, (0.0, 0.0, 0.0)) is None
    assert w.check(0.02, (0.03, 0.0, 0.01)) is None  # driving at 1.5 m/s
    assert w.check(1.02, (1.6, 0.0, 0.01)) is None  # a second without poses: the base may have driven that far
    why = w.check(1.04, (2.2, 0.0, 0.01))
    assert why is not None and "jumped 0.60 m" in why and w.jumps == 1
    assert w.check(1.06, (2.2, 0.0, math.radians(40))) is not None  # the heading jumped
    w.reset()
    assert w.check(2.0, (9.0, 9.0, 0.0)) is None
    # what the base was commanded bounds it tighter: 0.5 m in 150 ms at 0.3 m/s (0.5 m/s^2) is a jump
    w = LocalisationWatch(0.3, 20.0, 1.5, 1.7, max_accel=0.5, max_yaw_accel=1.5)
    w.check(0.0, (0.0, 0.0, 0.0), 0.3, 0.0)
    assert w.check(0.15, (0.5, 0.0, 0.0), 0.3, 0.0) is not None
    w.check(0.0, (0.0, 0.0, 0.0), 1.5, 0.0)
    assert w.check(0.15, (0.5, 0.0, 0.0), 1.5, 0.0) is None  # at full speed it could have driven that


def _planner_with_wall():
    from mapg_robot.config.robot import BaseConfig
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.planner import Planner
    from mapg_robot.config.motion import PlannerConfig

    grid = np.zeros((100, 100), np.int8)  # 5 m x 5 m free, walls around
    grid[[0, -1], :] = grid[:, [0, -1]] = 100
    cfg = PlannerConfig()
    return grid, (lambda g: Planner(Costmap.from_array(g, 0.05, (0.0, 0.0), **cfg.costmap_kwargs()), cfg, BaseConfig()))


def test_a_blocked_goal_is_replaced_by_the_nearest_free_pose():
    from mapg_robot.motion.planner import GoalCandidate
    from mapg_robot.nodes.replan import ActiveGoal, free_goals_near, goal_blocked

    grid, planner_of = _planner_with_wall()
    goal = (2.5, 2.5, 0.5)
    active = ActiveGoal([GoalCandidate(*goal), GoalCandidate(1.0, 1.0, 0.0)], 1, 0, goal, 2)
    assert not goal_blocked(planner_of(grid), goal)
    grid[48:53, 48:53] = 100  # a box dropped on the goal
    p = planner_of(grid)
    assert goal_blocked(p, goal)
    goals, dist = free_goals_near(p, active, 1.0)
    assert dist is not None and 0.3 < dist <= 1.0 and goals[0].yaw == 0.5 and p.is_valid(goals[0].x, goals[0].y)
    assert (goals[1].x, goals[1].y) == (1.0, 1.0)  # then the remaining candidates
    goals, dist = free_goals_near(p, active, 0.1)
    assert dist is None and [(g.x, g.y) for g in goals] == [(1.0, 1.0)]


def test_the_nearest_free_pose_is_on_the_robots_side_of_a_wall():
    from mapg_robot.motion.planner import GoalCandidate
    from mapg_robot.nodes.replan import ActiveGoal, free_goals_near

    grid, planner_of = _planner_with_wall()
    grid[:, 50:52] = 100  # a wall at x = 2.5 m; the robot at x = 1 m
    goal = (2.3, 2.5, 0.0)
    grid[40:61, 30:50] = 100  # and a box around the goal on the robot's side
    p = planner_of(grid)
    active = ActiveGoal([GoalCandidate(*goal)], 1, 0, goal, 2)
    anywhere, _ = free_goals_near(p, active, 1.5)
    reachable, _ = free_goals_near(p, active, 1.5, start_xy=(1.0, 1.0))
    assert anywhere and anywhere[0].x > 2.6  # through the wall: nearer, not reachable
    assert reachable and reachable[0].x < 2.5 and p.is_valid(reachable[0].x, reachable[0].y)
