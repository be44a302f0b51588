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


def test_drive_settings_shrink_the_budget_in_proportion_and_slow_down() -> None:
    base, pl, tr = BaseConfig(), PlannerConfig(), TrajectoryConfig()
    wide = drive_settings(False, base, pl, tr)
    assert (wide.base, wide.trajectory, wide.narrow) == (base, tr, False)
    assert wide.min_clearance_m == pytest.approx(trajectory_clearance_m(base, pl, tr))
    tight = drive_settings(True, base, pl, tr)
    ratio = pl.narrow_inflation_m / pl.inflation_m  # 0.03 / 0.08
    assert tight.narrow and tight.trajectory.max_deviation_m == pytest.approx(tr.max_deviation_m * ratio)
    assert tight.trajectory.simplify_tolerance_m == pytest.approx(tr.simplify_tolerance_m * ratio)
    assert tight.base.linear.velocity == pytest.approx(base.linear.velocity * pl.narrow_speed_scale)
    assert tight.base.linear.acceleration == base.linear.acceleration and tight.base.angular == base.angular
    assert tight.min_clearance_m == pytest.approx(FOOTPRINT + pl.narrow_inflation_m * (1 - tr.max_deviation_m
                                                                                       / pl.inflation_m))
    off = PlannerConfig(narrow_inflation_m=0.08)  # at the full inflation: no narrow passages
    assert off.narrowed() is None and drive_settings(True, base, off, tr) == drive_settings(False, base, off, tr)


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


def test_wide_doors_keep_the_full_margin_and_too_narrow_ones_stay_refused() -> None:
    wide = Planner(Costmap.from_array(two_rooms(1.3), RES, (0.0, 0.0)), cfg()).plan((2.0, 3.0, 0.0), [(6.0, 3.0, 0.0)])
    assert not wide.narrow and wide.min_clearance_m >= FOOTPRINT + 0.08
    with pytest.raises(PlanningError) as e:
        Planner(Costmap.from_array(two_rooms(0.9), RES, (0.0, 0.0)), cfg()).plan((2.0, 3.0, 0.0), [(6.0, 3.0, 0.0)])
    assert len(e.value.tried) == 1 and "footprint" in e.value.tried[0][1]  # the full margin's reason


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
    rig = Rig(map_path=yml)
    try:
        rig.pose((2.0, 3.0, 0.0), time.time_ns())
        doc = rig.result(rig.goal(Goal(6.0, 3.0, 0.0)))
    finally:
        rig.close()
    assert doc["status"] == "planned" and doc["narrow"] is True, doc
    assert "through a narrow passage" in doc["message"] and "narrow passage" in doc["notes"][0]
    v_max = BaseConfig().linear.velocity * PlannerConfig().narrow_speed_scale
    assert doc["length_m"] / doc["duration_s"] < v_max  # on average slower than the narrow speed limit
