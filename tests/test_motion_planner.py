"""Costmap and OMPL planner: known answers on hand-made grids, the default log's ground-truth map, a real grounding.

Budgets are generous (the planners stop early once solved and refined), so a loaded CI
machine does not turn a solvable query into a failure; speed is measured by
`mapg_robot.bench.motion_plan`, not here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mapg_robot.config.app import load_config
from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.errors import ConfigError
from mapg_robot.motion.costmap import FREE, OCCUPIED, UNKNOWN, Costmap, CostmapError
from mapg_robot.motion.plan_types import GoalCandidate, PlanningError, goals_from_grounding
from mapg_robot.motion.planner import Planner
from tests.conftest import REPO

RES = 0.05
R = 0.44 + 0.05  # default footprint + inflation
GT_MAP = REPO / "logs" / "default.gt.yaml"
BATHROOM, KITCHEN, LIVING = (1.725, 2.725, 0.0), (8.575, 6.575, math.pi / 2), (4.0, 7.5, 0.0)


def cfg(**kw) -> PlannerConfig:
    base = dict(seed=3, time_budget_s=2.0, max_time_s=5.0)
    base.update(kw)
    return PlannerConfig(**base)


def room(w_m: float = 8.0, h_m: float = 6.0) -> np.ndarray:
    """(H, W) int8 grid: free inside, a one-cell occupied border."""
    g = np.zeros((int(round(h_m / RES)), int(round(w_m / RES))), np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    return g


def wall_with_door(door_y: tuple[float, float] = (4.0, 5.3)) -> np.ndarray:
    """The room split by a wall at x = 4.0 m with a door (free gap) between door_y."""
    g = room()
    c = int(4.0 / RES)
    g[:, c - 1:c + 1] = 100
    g[int(door_y[0] / RES):int(door_y[1] / RES), c - 1:c + 1] = 0
    return g


def assert_valid_path(cm: Costmap, res, start, goal, step: float = 0.05) -> None:
    p = res.path_xyyaw
    assert p.ndim == 2 and p.shape[1] == 3 and len(p) >= 2
    np.testing.assert_allclose(p[0], start, atol=1e-9)
    np.testing.assert_allclose(p[-1][:2], goal[:2], atol=1e-9)
    assert math.isclose(math.remainder(p[-1][2] - goal[2], 2 * math.pi), 0.0, abs_tol=1e-9)
    clear = cm.clearance(p[:, :2])
    assert clear.min() >= R - 1e-9, f"a path point has clearance {clear.min():.3f} m < {R} m"
    seg = np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1]))
    assert seg.max() <= step + 1e-6
    assert res.length_m == pytest.approx(seg.sum())


# ---------------------------------------------------------------------- costmap
def test_cell_classes_follow_thresholds_and_unknown_setting() -> None:
    g = np.array([[-1, 0, 25, 30, 64, 65, 100]], np.int8)
    cm = Costmap.from_array(g, RES, (0.0, 0.0))
    assert cm.cells.tolist() == [[UNKNOWN, FREE, FREE, UNKNOWN, UNKNOWN, OCCUPIED, OCCUPIED]]
    xy = [(0.025 + RES * i, 0.025) for i in range(7)] + [(-1.0, 0.0)]
    assert cm.cell_class(xy).tolist() == [UNKNOWN, FREE, FREE, UNKNOWN, UNKNOWN, OCCUPIED, OCCUPIED, -1]
    assert cm.is_free(xy).tolist() == [False, True, True, False, False, False, False, False]
    open_ = Costmap.from_array(g, RES, (0.0, 0.0), unknown_is_free=True)
    assert open_.is_free(xy).tolist() == [True, True, True, True, True, False, False, False]


def test_clearance_is_the_distance_to_a_wall_face() -> None:
    g = np.zeros((80, 60), np.int8)
    g[:, :2] = 100  # wall covering x in [0, 0.1)
    cm = Costmap.from_array(g, RES, (0.0, 0.0), unknown_is_free=True)
    x = np.array([0.1, 0.2, 0.333, 0.8, 1.234])
    xy = np.column_stack([x, np.full_like(x, 2.0)])
    # everything outside the grid blocks too: its other edges are >= 1.7 m away from these points
    np.testing.assert_allclose(cm.clearance(xy), x - 0.1, atol=1e-9)
    near = cm.clearance(xy, "nearest")
    assert np.all(np.abs(near - (x - 0.1)) <= RES / 2 + 1e-9)
    assert cm.clearance([(0.05, 1.0)])[0] < 0 and cm.clearance([(-2.0, 1.0)])[0] < 0
    assert cm.is_free(xy, 0.3).tolist() == [False, False, False, True, True]


def test_constructors_agree_map_folder_message_and_array(tmp_path) -> None:
    from mapg_robot.mapping.occupancy import GridView, save_map
    from mapg_robot.msgs.nav import occupancy_grid_msg

    g = wall_with_door()
    g[10:20, 10:20] = -1
    save_map(GridView(g, RES, (-1.0, 2.0)), tmp_path / "map")
    a = Costmap.from_array(g, RES, (-1.0, 2.0))
    b = Costmap.from_map(tmp_path)  # folder with map.yaml
    c = Costmap.from_msg(occupancy_grid_msg(g, RES, (-1.0, 2.0), 0))
    for other in (b, c):
        assert other.origin_xy == pytest.approx(a.origin_xy) and other.resolution == pytest.approx(RES)
        np.testing.assert_array_equal(other.cells, a.cells)
        np.testing.assert_allclose(other.clearance_grid, a.clearance_grid)
    assert a.bounds == pytest.approx((-1.0, 7.0, 2.0, 8.0))


@pytest.mark.parametrize("grid, kw, match", [
    (np.zeros((0, 3), np.int8), {}, "non-empty 2D"),
    (np.full((3, 3), 0.5), {}, "integers"),
    (np.full((3, 3), 101), {}, "-1"),
    (np.zeros((3, 3), np.int8), {"resolution": 0.0}, "resolution"),
    (np.zeros((3, 3), np.int8), {"free_threshold": 70}, "thresholds"),
])
def test_bad_grids_are_one_sentence(grid, kw, match) -> None:
    res = kw.pop("resolution", RES)
    with pytest.raises(CostmapError, match=match):
        Costmap.from_array(grid, res, (0.0, 0.0), **kw)


def test_missing_map_folder_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(CostmapError, match="no occupancy map"):
        Costmap.from_map(tmp_path)


def test_planner_config_is_a_section_of_the_app_config() -> None:
    c = load_config(environ={"MAPG_PLANNER__PLANNER": "bitstar", "MAPG_PLANNER__INFLATION_M": "0.1"})
    assert c.planner.planner == "bitstar" and c.planner.inflation_m == 0.1
    with pytest.raises(ConfigError, match="planner"):
        load_config(environ={"MAPG_PLANNER__FREE_THRESHOLD": "80"})
    with pytest.raises(ConfigError, match="planner.planner"):
        load_config(environ={"MAPG_PLANNER__PLANNER": "prm"})


# ---------------------------------------------------------------------- planning, known answers
@pytest.mark.parametrize("planner", ["rrtstar", "informed_rrtstar", "bitstar"])
def test_open_room_path_is_the_straight_line(planner) -> None:
    cm = Costmap.from_array(room(), RES, (0.0, 0.0))
    start, goal = (1.0, 1.0, 0.0), (6.5, 4.5, 2.0)
    res = Planner(cm, cfg(planner=planner)).plan(start, [goal])
    assert_valid_path(cm, res, start, goal)
    straight = math.hypot(5.5, 3.5)
    assert straight - 1e-9 <= res.length_m <= 1.02 * straight
    assert res.status == "planned" and res.goal_index == 0 and res.tried == [] and res.planner == planner
    # yaw is free for the disc footprint: it turns evenly from the start's to the goal's
    yaw = np.unwrap(res.path_xyyaw[:, 2])
    assert np.all(np.diff(yaw) >= -1e-9) and yaw[-1] == pytest.approx(2.0)


@pytest.mark.parametrize("planner", ["rrtstar", "bitstar"])
def test_a_wall_forces_the_path_through_the_door(planner) -> None:
    cm = Costmap.from_array(wall_with_door((4.0, 5.3)), RES, (0.0, 0.0))
    start, goal = (2.0, 1.5, 0.0), (6.0, 1.5, 0.0)
    res = Planner(cm, cfg(planner=planner)).plan(start, [goal])
    assert_valid_path(cm, res, start, goal)
    p = res.path_xyyaw
    crossing = p[np.abs(p[:, 0] - 4.0) < 0.1]
    assert len(crossing) > 0 and np.all((crossing[:, 1] > 4.0 + R - 0.01) & (crossing[:, 1] < 5.3 - R + 0.01))
    # the shortest route touches the door's clearance circle: via (4, 4.0 + R) it is ~7.2 m
    via = (4.0, 4.0 + R)
    shortest = math.dist(start[:2], via) + math.dist(via, goal[:2])
    assert shortest - 0.05 <= res.length_m <= 1.1 * shortest


def test_a_door_too_narrow_for_the_footprint_is_refused_without_planning() -> None:
    cm = Costmap.from_array(wall_with_door((4.0, 4.8)), RES, (0.0, 0.0))  # 0.8 m < 2 * 0.49 m
    with pytest.raises(PlanningError, match="not reachable from the start") as e:
        Planner(cm, cfg()).plan((2.0, 1.5, 0.0), [(6.0, 1.5, 0.0)])
    assert len(e.value.tried) == 2 and "0.44 m footprint" in e.value.tried[0][1]  # the full margin, then
    assert e.value.tried[1][1].endswith("(footprint + 0.03 m)")  # the narrow passages' margin


def test_goal_inside_an_obstacle_falls_back_to_the_next_goal_with_the_reason() -> None:
    g = room()
    g[60:80, 100:120] = 100  # a 1 m x 1 m block at x 5..6, y 3..4
    cm = Costmap.from_array(g, RES, (0.0, 0.0))
    goals = [GoalCandidate(5.5, 3.5, 0.0, "inside the block"), GoalCandidate(9.0, 3.0, 0.0, "outside the map"),
             GoalCandidate(6.5, 1.5, 1.0, "free")]
    start = (1.0, 1.0, 0.0)
    res = Planner(cm, cfg()).plan(start, goals)
    assert res.goal_index == 2 and res.goal_label == "free" and res.status == "fallback"
    assert res.goal_xyyaw == pytest.approx((6.5, 1.5, 1.0))
    assert [r for _, r in res.tried] == ["inside the block: inside an obstacle", "outside the map: outside the map"]
    assert_valid_path(cm, res, start, (6.5, 1.5, 1.0))


def test_a_goal_just_too_close_to_a_wall_moves_a_little() -> None:
    cm = Costmap.from_array(room(), RES, (0.0, 0.0))
    res = Planner(cm, cfg()).plan((2.0, 2.0, 0.0), [(0.50, 3.0, 0.5)])  # 0.45 m from the wall face, 0.54 needed
    gx, gy, gyaw = res.goal_xyyaw
    assert res.goal_index == 0 and 0.05 <= math.hypot(gx - 0.50, gy - 3.0) <= 0.15 and gyaw == 0.5
    assert any("moved" in n for n in res.notes)
    assert_valid_path(cm, res, (2.0, 2.0, 0.0), res.goal_xyyaw)


def test_unknown_space_blocks_unless_configured_free() -> None:
    g = room()
    g[1:-1, 78:82] = -1  # an unexplored strip across the room at x 3.9..4.1
    start, goal = (2.0, 1.5, 0.0), (6.0, 1.5, 0.0)
    blocked = Costmap.from_array(g, RES, (0.0, 0.0))
    with pytest.raises(PlanningError, match="not reachable"):
        Planner(blocked, cfg()).plan(start, [goal])
    free = Costmap.from_array(g, RES, (0.0, 0.0), unknown_is_free=True)
    res = Planner(free, cfg(unknown_is_free=True)).plan(start, [goal])
    assert res.length_m == pytest.approx(4.0, rel=0.02)  # straight through the unknown strip


@pytest.mark.parametrize("space", ["reeds_shepp", "dubins"])
def test_diff_drive_path_is_valid_and_ends_at_the_goal_heading(space) -> None:
    cm = Costmap.from_array(wall_with_door((3.5, 5.5)), RES, (0.0, 0.0))
    start, goal, rho, step = (2.0, 1.5, 0.0), (6.0, 1.5, math.pi), 0.4, 0.05
    res = Planner(cm, cfg(diff_space=space, turning_radius_m=rho, densify_step_m=step),
                  BaseConfig(kind="diff")).plan(start, [goal])
    assert_valid_path(cm, res, start, goal, step=step)
    p = res.path_xyyaw
    d = np.diff(p[:, :2], axis=0)
    heading = np.column_stack([np.cos(p[:-1, 2]), np.sin(p[:-1, 2])])
    along = np.sum(d * heading, axis=1)
    lateral = np.abs(d[:, 0] * heading[:, 1] - d[:, 1] * heading[:, 0])
    # along its heading only: an arc of length <= step and radius >= rho leaves the start
    # tangent by at most step^2 / (2 rho) (3 mm here); a sideways step would be 50 mm
    assert np.all(lateral <= step ** 2 / (2 * rho) + 1e-6)
    if space == "dubins":
        assert np.all(along >= -1e-9)  # forward only


def test_start_in_collision_escapes_within_the_radius_else_refuses() -> None:
    cm = Costmap.from_array(room(), RES, (0.0, 0.0))
    start, goal = (0.35, 2.0, 0.0), (5.0, 2.0, 0.0)  # 0.30 m from the wall face, needs 0.49 m
    res = Planner(cm, cfg(start_escape_m=0.3)).plan(start, [goal])
    np.testing.assert_allclose(res.path_xyyaw[0], start)
    assert any("escaped" in n for n in res.notes)
    assert cm.clearance(res.path_xyyaw[1:, :2]).min() >= R - 1e-9
    with pytest.raises(PlanningError, match=r"start \(0.35, 2.00\) is too close to an obstacle"):
        Planner(cm, cfg(start_escape_m=0.1)).plan(start, [goal])
    with pytest.raises(PlanningError, match="finite"):
        Planner(cm, cfg()).plan((math.nan, 1.0, 0.0), [goal])


def test_goal_at_the_start_turns_in_place_and_bad_goals_are_refused() -> None:
    cm = Costmap.from_array(room(), RES, (0.0, 0.0))
    res = Planner(cm, cfg()).plan((2.0, 2.0, 0.0), [(2.0, 2.0, 1.5)])
    np.testing.assert_allclose(res.path_xyyaw, [(2.0, 2.0, 0.0), (2.0, 2.0, 1.5)])
    assert res.length_m == 0.0
    with pytest.raises(PlanningError, match=r"goal 0 must be \(x, y\)"):
        Planner(cm, cfg()).plan((2.0, 2.0, 0.0), [(2.0,)])
    with pytest.raises(PlanningError, match="no goal was given"):
        Planner(cm, cfg()).plan((2.0, 2.0, 0.0), [])


def test_planner_from_a_message_uses_the_config_semantics() -> None:
    from mapg_robot.msgs.nav import occupancy_grid_msg

    g = room()
    g[1:-1, 78:82] = -1
    msg = occupancy_grid_msg(g, RES, (0.0, 0.0), 0)
    assert Planner.for_msg(msg, cfg(unknown_is_free=True)).costmap.unknown_is_free
    with pytest.raises(PlanningError, match="unknown_is_free"):
        Planner(Costmap.from_msg(msg), cfg(unknown_is_free=True))


def test_seeded_plans_repeat() -> None:
    cm = Costmap.from_array(wall_with_door(), RES, (0.0, 0.0))
    c = cfg(refine_s=0.0, simplify_s=0.0)  # stop at the first solution: no wall-clock dependence
    a, b = (Planner(cm, c).plan((2.0, 1.5, 0.0), [(6.0, 1.5, 0.0)]) for _ in range(2))
    np.testing.assert_array_equal(a.path_xyyaw, b.path_xyyaw)


# ---------------------------------------------------------------------- the default log's map
@pytest.fixture(scope="module")
def gt_costmap() -> Costmap:
    return Costmap.from_map(GT_MAP)


@pytest.mark.parametrize("planner", ["rrtstar", "bitstar"])
def test_ground_truth_map_bathroom_to_kitchen(gt_costmap, planner) -> None:
    res = Planner(gt_costmap, cfg(planner=planner)).plan(BATHROOM, [KITCHEN])
    assert_valid_path(gt_costmap, res, BATHROOM, KITCHEN)
    assert 1.1 * math.dist(BATHROOM[:2], KITCHEN[:2]) < res.length_m < 14.0
    # openings of the map's walls (read off the PGM): bathroom -> hallway at y 3.76 is x 1.2..2.4;
    # the hallway's north wall (y 5.65) opens at x 1.2..2.5 (living room) and 8.05..9.35 (kitchen)
    p = res.path_xyyaw
    south = p[np.abs(p[:, 1] - 3.76) < 0.05, 0]
    north = p[np.abs(p[:, 1] - 5.65) < 0.05, 0]
    assert len(south) and np.all((south > 1.2 + R - 0.02) & (south < 2.4 - R + 0.02))
    assert len(north) and np.all(((north > 1.2) & (north < 2.5)) | ((north > 8.05) & (north < 9.35)))


def test_real_grounding_goal_is_planned_to(gt_costmap) -> None:
    from mapg_robot.grounding.pipeline import Grounder
    from mapg_robot.grounding.sources import load_source

    src = load_source(REPO / "logs" / "default.gt.json")
    g = Grounder().ground("go two meters to the right of the fridge", src.graph, src.freespace, LIVING)
    assert g.status == "grounded"
    goals = goals_from_grounding(g, max_goals=5)
    assert goals[0].label == "nav_pose" and len(goals) == 5 and goals[1].yaw == pytest.approx(g.nav_pose[2])
    res = Planner(gt_costmap, cfg()).plan(LIVING, goals)
    assert res.goal_index == 0 and res.status == "planned" and res.notes == []  # the nav pose needs no snap
    assert res.goal_xyyaw == pytest.approx(tuple(g.nav_pose))
    assert_valid_path(gt_costmap, res, LIVING, res.goal_xyyaw)
    with pytest.raises(PlanningError, match="no goal"):
        goals_from_grounding(dataclasses.replace(g, nav_pose=None, waypoints=[]))


def test_a_start_on_unseen_cells_plans_the_robot_cells_are_free_by_definition() -> None:
    """A robot that has not moved yet stands on cells its sensors never saw (issue 12): it plans."""
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.planner import Planner

    grid = np.zeros((80, 80), np.int8)
    grid[30:50, 5:25] = -1                       # unseen around the start (0.75, 2.0), 0.05 m cells
    cm = Costmap.from_array(grid, 0.05, (0.0, 0.0))
    res = Planner(cm).plan((0.75, 2.0, 0.0), [(2.5, 2.0, 0.0)])
    assert res.path_xyyaw[-1][:2] == pytest.approx([2.5, 2.0], abs=0.01)
    assert any("unseen cells around the robot taken as free" in n for n in res.notes)
    grid[38:42, 13:17] = 100                     # a known obstacle under the robot is not freed
    with pytest.raises(Exception, match="inside an obstacle|no collision-free pose"):
        Planner(Costmap.from_array(grid, 0.05, (0.0, 0.0))).plan((0.75, 2.0, 0.0), [(2.5, 2.0, 0.0)])
