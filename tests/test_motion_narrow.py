"""Narrow passages: a goal that only a gap narrower than footprint + inflation leads to.

Known answers on hand-made grids (5 cm cells, the default 0.44 m footprint): a 1.1 m door has
0.525 m clearance at its middle (costmap convention), between the narrow margin's need (0.44 + 0.03 + check margin
0.018 = 0.488 m) and the full margin's (0.44 + 0.08 + 0.018 = 0.538 m).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.goals import nav_pose
from mapg_robot.motion.costmap import Costmap, trajectory_clearance_m
from mapg_robot.motion.narrow import drive_settings
from mapg_robot.motion.planner import GoalCandidate, Planner, PlanningError
from mapg_robot.motion.trajectory import time_parameterize

RES = 0.05
FOOTPRINT = BaseConfig().footprint_radius


def cfg(**kw) -> PlannerConfig:
    return PlannerConfig(**{"seed": 3, "time_budget_s": 2.0, "max_time_s": 5.0, **kw})


def two_rooms(door_m: float) -> np.ndarray:
    """8 x 6 m, a wall at x = 4 m with a door from y = 4.0 m, `door_m` wide; row 0 is y = 0."""
    g = np.zeros((120, 160), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[:, 79:81] = 100
    g[80:80 + int(round(door_m / RES)), 79:81] = 0
    return g


def test_drive_settings_give_a_narrow_plan_its_own_deviation_budget_and_half_speed() -> None:
    base, pl, tr = BaseConfig(), PlannerConfig(), TrajectoryConfig()
    wide = drive_settings(False, base, pl, tr)
    assert (wide.base, wide.trajectory, wide.narrow) == (base, tr, False)
    assert wide.min_clearance_m == pytest.approx(trajectory_clearance_m(base, pl, tr))
    tight = drive_settings(True, base, pl, tr)
    assert tight.narrow and tight.trajectory.max_deviation_m == pytest.approx(tr.narrow_max_deviation_m)
    assert tight.trajectory.simplify_tolerance_m == pytest.approx(tr.narrow_max_deviation_m / 2)
    assert tight.base.linear.velocity == pytest.approx(base.linear.velocity * pl.narrow_speed_scale)
    assert tight.base.linear.acceleration == base.linear.acceleration and tight.base.angular == base.angular
    assert tight.min_clearance_m == pytest.approx(FOOTPRINT + 0.03 - 0.01)
    off = PlannerConfig(narrow_inflation_m=0.08)  # at the full inflation: no narrow passages
    assert off.narrowed() is None and drive_settings(True, base, off, tr) == drive_settings(False, base, off, tr)


def test_a_narrow_trajectory_stays_outside_the_collision_monitors_approach_zone() -> None:
    """A trajectory inside the monitor's approach zone (footprint + 2 cm) would be throttled to a crawl."""
    from mapg_robot.config.collision import default_polygons

    approach = [p for p in default_polygons() if p.action == "approach"]
    assert approach and all(p.radius is not None for p in approach)
    tight = drive_settings(True, BaseConfig(), PlannerConfig(), TrajectoryConfig())
    assert max(p.radius for p in approach) <= tight.min_clearance_m


def test_a_narrow_deviation_budget_beyond_the_narrow_margin_is_refused() -> None:
    from mapg_robot.config.app import AppConfig

    with pytest.raises(ValueError, match="narrow_max_deviation_m"):
        AppConfig(trajectory={"narrow_max_deviation_m": 0.04})
    AppConfig(trajectory={"narrow_max_deviation_m": 0.04}, planner={"narrow_inflation_m": 0.08})  # off: unchecked


def test_a_door_only_the_narrow_margin_fits_is_planned_slow_and_close() -> None:
    cm = Costmap.from_array(two_rooms(1.1), RES, (0.0, 0.0))
    start, goal = (2.0, 3.0, 0.0), (6.0, 3.0, 0.0)
    res = Planner(cm, cfg()).plan(start, [goal])
    assert res.narrow and res.goal_index == 0 and "narrow passage" in res.notes[0]
    assert any("footprint + 0.08" in why for _, why in res.tried)  # what the full margin said
    assert FOOTPRINT + 0.03 <= res.min_clearance_m < FOOTPRINT + 0.08
    np.testing.assert_allclose(res.path_xyyaw[-1][:2], goal[:2], atol=1e-9)
    pl = cfg()
    drive = drive_settings(res.narrow, BaseConfig(), pl, TrajectoryConfig())
    traj = time_parameterize(res.path_xyyaw, drive.base, drive.trajectory, costmap=cm,
                             min_clearance_m=drive.min_clearance_m)
    t, pos, vel, _ = traj.sample_grid(100.0)
    assert np.hypot(vel[:, 0], vel[:, 1]).max() <= BaseConfig().linear.velocity * pl.narrow_speed_scale + 1e-6
    assert cm.clearance(pos[:, :2]).min() >= drive.min_clearance_m - 1e-6
    with pytest.raises(PlanningError, match="not reachable from the start"):  # narrow passages off
        Planner(cm, cfg(narrow_inflation_m=0.08)).plan(start, [goal])


def test_a_corner_whose_cells_connect_but_no_continuous_path_keeps_the_full_margin_is_planned_narrow() -> None:
    """A real live map (tests/data/live_maps/README.md): the cell-centre components say the goal is connected at
    the full margin, RRT* finds no continuous path there, so the goal is planned at the narrow margin."""
    from pathlib import Path

    cm = Costmap.from_map(Path(__file__).parent / "data" / "live_maps" / "s102_bedroom_corner.yaml",
                          **PlannerConfig().costmap_kwargs())
    pl = Planner(cm, PlannerConfig(seed=3, max_time_s=1.0))
    start, goal = (2.18, 1.678, 0.096), (6.675, 2.375, 2.3067)
    assert pl._label(*start[:2]) == pl._label(*goal[:2]) != 0  # the necessary condition holds at the full margin
    res = pl.plan(start, [goal])
    assert res.narrow and res.goal_index == 0 and res.status == "planned"
    assert [why for _, why in res.tried] == ["goal 0: no path found within 1.00 s (rrtstar) (footprint + 0.08 m)"]
    assert res.min_clearance_m >= FOOTPRINT + 0.03
    np.testing.assert_allclose(res.path_xyyaw[-1][:2], goal[:2], atol=1e-9)


def test_a_replan_of_a_narrow_goal_starts_at_the_narrow_margin() -> None:
    cm = Costmap.from_array(two_rooms(1.1), RES, (0.0, 0.0))
    res = Planner(cm, cfg()).plan((2.5, 3.2, 0.0), [(6.0, 3.0, 0.0)], narrow_first=True)
    assert res.narrow and res.goal_index == 0 and res.tried == []  # the full margin was not searched again
    wide = Planner(cm, cfg()).plan((2.0, 3.0, 0.0), [(3.0, 2.0, 0.0)], narrow_first=True)
    assert wide.narrow  # narrow first means narrow: a replan does not switch margins on the way


def test_wide_doors_keep_the_full_margin_and_too_narrow_ones_stay_refused() -> None:
    wide = Planner(Costmap.from_array(two_rooms(1.3), RES, (0.0, 0.0)), cfg()).plan((2.0, 3.0, 0.0), [(6.0, 3.0, 0.0)])
    assert not wide.narrow and wide.min_clearance_m >= FOOTPRINT + 0.08
    with pytest.raises(PlanningError) as e:
        Planner(Costmap.from_array(two_rooms(0.9), RES, (0.0, 0.0)), cfg()).plan((2.0, 3.0, 0.0), [(6.0, 3.0, 0.0)])
    assert [why.endswith("(footprint + 0.03 m)") for _, why in e.value.tried] == [False, True]  # both margins'


def test_a_start_inside_a_narrow_door_leaves_it_slowly_instead_of_jumping_out() -> None:
    cm = Costmap.from_array(two_rooms(1.1), RES, (0.0, 0.0))
    res = Planner(cm, cfg()).plan((4.0, 4.55, 0.0), [(2.0, 3.0, 0.0)])
    assert res.narrow and not any("escaped" in n for n in res.notes)
    np.testing.assert_allclose(res.path_xyyaw[0][:2], (4.0, 4.55), atol=1e-9)


def test_a_goal_too_close_to_a_box_is_not_snapped_at_the_narrow_margin() -> None:
    """Only a goal that stands clear at the narrow margin is taken there: no snapping closer to obstacles."""
    g = np.zeros((120, 160), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[30:50, 56:64] = 100  # a box at x 2.8-3.2, y 1.5-2.5
    cm = Costmap.from_array(g, RES, (0.0, 0.0))
    goals = [(2.33, 2.025, 0.0), (1.5, 1.5, 0.0)]  # clearance 0.47 m: the narrow margin's snap would take it
    res = Planner(cm, cfg(goal_snap_m=0.08)).plan((1.0, 4.0, 0.0), goals)  # the full margin's snap needs 0.105 m
    assert not res.narrow and res.goal_index == 1  # not moved 6 cm and driven narrow beside the box


def test_the_first_goal_through_a_narrow_door_wins_over_a_later_wide_one() -> None:
    cm = Costmap.from_array(two_rooms(1.1), RES, (0.0, 0.0))
    goals = [GoalCandidate(6.0, 3.0, 0.0, "nav_pose"), GoalCandidate(3.0, 3.0, 0.0, "waypoint 0")]
    res = Planner(cm, cfg()).plan((2.0, 3.0, 0.0), goals)
    assert res.narrow and res.goal_index == 0 and res.goal_label == "nav_pose"
    same_side = Planner(cm, cfg()).plan((2.0, 3.0, 0.0), [GoalCandidate(3.0, 2.0, 0.0), goals[0]])
    assert not same_side.narrow and same_side.goal_index == 0


def test_nav_pose_behind_a_narrow_door_uses_the_narrow_margin() -> None:
    fs = FreeSpace.from_occupancy(two_rooms(1.1), RES, (0.0, 0.0))
    robot, goal = (2.0, 3.0, 0.0), (6.0, 3.0, 0.0)
    nv = nav_pose(goal, fs, FOOTPRINT, robot_pose=robot)
    assert nv.reachable and nv.connected_to_robot and nv.distance_to_goal == pytest.approx(0.0)
    assert "narrow passage" in nv.note
    off = nav_pose(goal, fs, FOOTPRINT, robot_pose=robot, planner_cfg=PlannerConfig(narrow_inflation_m=0.08))
    assert off.reachable and off.x < 4.0 and off.distance_to_goal > 2.0  # the robot's own room only
    wide = nav_pose(goal, FreeSpace.from_occupancy(two_rooms(1.3), RES, (0.0, 0.0)), FOOTPRINT, robot_pose=robot)
    assert wide.distance_to_goal == pytest.approx(0.0) and wide.note == ""


def test_nav_pose_beside_a_wall_keeps_the_full_margin() -> None:
    """Standing 5 cm closer to the same wall is no reason for the narrow margin."""
    fs = FreeSpace.from_occupancy(two_rooms(1.3), RES, (0.0, 0.0))
    nv = nav_pose((3.98, 2.0, 0.0), fs, FOOTPRINT, robot_pose=(2.0, 3.0, 0.0))  # at the wall's face
    assert nv.reachable and "narrow" not in nv.note
    assert fs.clearance()[int(nv.y / RES), int(nv.x / RES)] >= FOOTPRINT + 0.08
    assert math.isclose(nv.distance_to_goal, 3.98 - nv.x, abs_tol=0.08)


def test_the_planner_node_drives_a_narrow_door_slower_and_says_so(tmp_path) -> None:
    """A real PlannerNode on a map folder with the 1.1 m door, over loopback Zenoh."""
    from mapg_robot.mapping.grid_view import GridView
    from mapg_robot.mapping.occupancy_files import save_map
    from tests.test_planner_stale_pose import Goal, Rig

    _, yml = save_map(GridView(two_rooms(1.1), RES, (0.0, 0.0)), tmp_path / "map")
    from mapg_robot.bench.motion_live import Inbox

    rig = Rig(map_path=yml)
    trajs = Inbox()
    rig.probe.subscribe(rig.cfg.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory", trajs)
    rig.node.traj_pub.wait_for_subscribers(10.0)
    try:
        rig.pose((2.0, 3.0, 0.0), time.time_ns())
        doc = rig.result(rig.goal(Goal(6.0, 3.0, 0.0)))
        got = trajs.wait_for(lambda _t, m: True, 30.0)
        rig_traj = [None if got is None else got[1]]
    finally:
        rig.close()
    assert doc["status"] == "planned" and doc["narrow"] is True, doc
    assert "through a narrow passage" in doc["message"] and "narrow passage" in doc["notes"][0]
    traj = rig_traj[0]
    assert traj is not None, "no trajectory message for the plan"
    from mapg_robot.msgs.trajectory import multidof_trajectory_to_arrays

    _, _, vel, _ = multidof_trajectory_to_arrays(traj)
    peak = float(np.hypot(vel[:, 0], vel[:, 1]).max())
    v_max = BaseConfig().linear.velocity * PlannerConfig().narrow_speed_scale
    assert 0.5 * v_max < peak <= v_max + 1e-6  # the 4 m path reaches the narrow limit, never the full 1.5 m/s
