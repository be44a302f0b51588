"""One clearance convention from grounding to trajectory: nav poses plan without snapping, the
trajectory keeps the footprint's clearance on the costmap, and the config ties the margins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.app import load_config
from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.errors import ConfigError
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.motion.costmap import Costmap, required_clearance_m, trajectory_clearance_m
from mapg_robot.motion.plan_types import goals_from_grounding
from mapg_robot.motion.planner import Planner
from mapg_robot.motion.trajectory import TrajectoryError, time_parameterize
from tests.conftest import REPO

RES = 0.05
BASE = BaseConfig()  # footprint 0.44 m
HZ = 100.0


def walls(w_m: float, h_m: float) -> np.ndarray:
    g = np.zeros((int(h_m / RES), int(w_m / RES)), dtype=np.int8)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    return g


def door_map(width_m: float) -> np.ndarray:
    """8 x 6 m room split at x = 4 m by a wall with a door `width_m` wide centred at y = 3 m."""
    g = walls(8.0, 6.0)
    c = int(4.0 / RES)
    g[:, c - 1:c + 1] = 100
    lo, hi = int(round((3.0 - width_m / 2) / RES)), int(round((3.0 + width_m / 2) / RES))
    g[lo:hi, c - 1:c + 1] = 0
    return g


def test_one_required_clearance_for_planner_and_free_space() -> None:
    cfg = PlannerConfig(inflation_m=0.07)
    cm = Costmap.from_array(door_map(1.4), RES, (0.0, 0.0))
    pl = Planner(cm, cfg, BASE)
    assert pl.radius_m == pytest.approx(0.44 + 0.07) == required_clearance_m(BASE, cfg)
    assert pl.check_radius_m == pytest.approx(0.44 + 0.07 + 0.5 * RES / math.sqrt(2))
    assert pl.check_radius_m == required_clearance_m(0.44, cfg, RES)
    fs = FreeSpace.from_occupancy(door_map(1.4), RES, (0.0, 0.0))
    np.testing.assert_array_equal(fs.clearance(), cm.clearance_grid)  # same grid -> same clearance, same convention
    assert fs.clearance()[60, 20] == pytest.approx(1.025 - RES)  # cell centre x 1.025, the wall cell ends at x 0.05
    labels, n = fs.components(0.44, cfg)
    np.testing.assert_array_equal(labels, cm.components(pl.check_radius_m))
    assert n == 1  # a 1.4 m door passes a 2 * 0.528 m disc


def test_grounded_nav_poses_plan_without_snapping() -> None:
    from mapg_robot.grounding.pipeline import Grounder
    from mapg_robot.grounding.sources import load_source

    src = load_source(REPO / "logs" / "default.gt.json")
    cm = Costmap.from_map(REPO / "logs" / "default.gt.yaml")
    pl = Planner(cm, PlannerConfig(seed=1, time_budget_s=1.0, max_time_s=2.0, refine_s=0.0, simplify_s=0.0))
    grounder = Grounder()
    commands = ["go to the fridge", "go to the sofa", "go to the bed", "go to the toilet", "go to the desk",
                "go in front of the tv", "go one meter in front of the oven", "go to the dining table",
                "go to the washing machine", "go to the bathtub", "go to the wardrobe", "go to the kitchen island",
                "go two meters to the right of the fridge", "go to the coffee table", "go to the dresser",
                "go to the bicycle", "go to the shoe rack", "go to the left of the bed", "go behind the sofa",
                "go to the dishwasher", "go next to the sink", "go to the bookshelf"]
    starts = [(4.0, 7.5, 0.0), (1.725, 2.725, 0.0)]  # living room, bathroom
    planned = 0
    for k, text in enumerate(commands):
        start = starts[k % 2]
        g = grounder.ground(text, src.graph, src.freespace, start)
        if g.nav_pose is None or g.status != "grounded":
            continue
        res = pl.plan(start, goals_from_grounding(g, max_goals=1))
        assert res.notes == [], (text, res.notes)  # no start escape, no goal snap
        assert res.goal_index == 0 and res.goal_xyyaw == pytest.approx(tuple(g.nav_pose)), text
        assert res.min_clearance_m >= pl.radius_m - 1e-9
        planned += 1
    assert planned >= 15


def _corner_clearance(traj, cm: Costmap) -> float:
    _, pose, _, _ = traj.sample_grid(HZ)
    return float(cm.clearance(pose[:, :2]).min())


def test_trajectory_through_a_narrow_door_keeps_the_footprint_clearance() -> None:
    cm = Costmap.from_array(door_map(1.15), RES, (0.0, 0.0))  # 1.15 m door: 6 cm to spare each side at R + margin
    pl = Planner(cm, PlannerConfig(seed=2, time_budget_s=1.0, max_time_s=3.0), BASE)
    res = pl.plan((1.5, 1.0, 0.0), [(6.5, 5.0, 0.0)])
    assert res.min_clearance_m >= pl.radius_m - 1e-9
    # a generous deviation budget lets corners bulge toward the door frame; the costmap check slows them
    loose = TrajectoryConfig(max_deviation_m=0.25, simplify_tolerance_m=0.03)
    checked = time_parameterize(res.path_xyyaw, BASE, loose, costmap=cm)
    assert _corner_clearance(checked, cm) >= BASE.footprint_radius
    default = time_parameterize(res.path_xyyaw, BASE, TrajectoryConfig(), costmap=cm)
    assert _corner_clearance(default, cm) >= BASE.footprint_radius
    unchecked = time_parameterize(res.path_xyyaw, BASE, loose)
    assert checked.duration >= unchecked.duration - 1e-9


def test_clearance_check_slows_a_corner_that_would_cut_too_close() -> None:
    # an L-shaped corridor 1.3 m wide: the path keeps 0.65 m in the middle, a 0.4 m bulge does not
    g = np.full((int(6.0 / RES), int(6.0 / RES)), 100, dtype=np.int8)
    g[int(0.5 / RES):int(1.8 / RES), int(0.5 / RES):int(5.5 / RES)] = 0  # along x, y 0.5..1.8
    g[int(0.5 / RES):int(5.5 / RES), int(4.2 / RES):int(5.5 / RES)] = 0  # up along y, x 4.2..5.5
    cm = Costmap.from_array(g, RES, (0.0, 0.0))
    path = np.array([(1.0, 1.15, 0.0), (4.85, 1.15, 0.0), (4.85, 5.0, 0.0)])
    loose = TrajectoryConfig(max_deviation_m=0.4, simplify_tolerance_m=0.0)
    unchecked = time_parameterize(path, BASE, loose)
    assert _corner_clearance(unchecked, cm) < BASE.footprint_radius  # the corner bulges into the wall
    checked = time_parameterize(path, BASE, loose, costmap=cm)
    assert _corner_clearance(checked, cm) >= BASE.footprint_radius
    assert checked.corner_speeds[1] < unchecked.corner_speeds[1] and checked.duration > unchecked.duration
    with pytest.raises(TrajectoryError, match="clearance"):  # a path that itself comes too close
        time_parameterize(path, BASE, loose, costmap=cm, min_clearance_m=0.7)


def test_config_ties_the_deviation_budget_to_the_inflation() -> None:
    assert TrajectoryConfig().max_deviation_m <= PlannerConfig().inflation_m
    load_config(None, environ={})
    with pytest.raises(ConfigError, match=r"trajectory.max_deviation_m \(0.2 m\) must not exceed planner.inflation_m"):
        load_config(None, environ={"MAPG_TRAJECTORY__MAX_DEVIATION_M": "0.2"})
    ok = load_config(None, environ={"MAPG_TRAJECTORY__MAX_DEVIATION_M": "0.2", "MAPG_PLANNER__INFLATION_M": "0.2"})
    assert ok.trajectory.max_deviation_m == 0.2
    assert trajectory_clearance_m(BASE, ok.planner, ok.trajectory) == pytest.approx(0.44)  # no margin left


def test_the_trajectory_keeps_a_safety_margin_beyond_the_footprint() -> None:
    """Defaults: the path keeps 0.44 + 0.08 m, the corners may cut 0.05 m of it, so the timed
    trajectory keeps 0.47 m on the map: 3 cm for localisation, tracking and map error (a closed-loop
    run once touched a bicycle's wheel end with a trajectory that kept only the footprint)."""
    planner, traj = PlannerConfig(), TrajectoryConfig()
    assert trajectory_clearance_m(BASE, planner, traj) == pytest.approx(0.44 + 0.08 - 0.05)
    assert trajectory_clearance_m(0.3, PlannerConfig(inflation_m=0.15), traj) == pytest.approx(0.40)
