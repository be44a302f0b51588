"""bench/motion_reach.py: why a goal was not reachable in a live map, on known grids.

Two 4 m x 4 m rooms side by side, joined by a doorway in the wall at x = 4 m; the robot in the
left room, the goal in the right one (map frame = grid frame, 5 cm cells)."""

from __future__ import annotations

import numpy as np

from mapg_robot.bench.motion_reach import reach_report
from mapg_robot.config.grounding import GroundingConfig
from mapg_robot.config.motion import PlannerConfig
from mapg_robot.mapping.grid_view import GridView
from mapg_robot.scenegraph.io import to_dict
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph

RES = 0.05
START, GOAL = (2.0, 2.0), (6.0, 2.0)


def _grid(door_m: float) -> GridView:
    g = np.zeros((80, 160), np.int8)            # 4 m x 8 m, all free
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = 100
    g[:, 80] = 100                               # the wall at x = 4 m
    half = int(round(door_m / RES / 2))
    g[40 - half:40 + half, 80] = 0               # the doorway around y = 2 m
    return GridView(g, RES, (0.0, 0.0))


def _graph(objects=(), rooms=("left", "right")) -> dict:
    sg = SceneGraph()
    for oid, label, center, size in objects:
        sg.add_object(ObjectNode(oid, {label: 1.0}, list(center), list(size)))
    polys = {"left": [[0, 0], [4, 0], [4, 4], [0, 4]], "right": [[4, 0], [8, 0], [8, 4], [4, 4]]}
    for r in rooms:
        sg.add_room(RoomNode(f"{r}_0", "room", polys[r]))
    return to_dict(sg)


def _report(graph, grid):
    return reach_report(graph, grid, START, GOAL, GroundingConfig(), PlannerConfig())


def test_an_open_doorway_is_reachable() -> None:
    out = _report(_graph(), _grid(1.4))
    assert out["reachable"] is True and out["required_m"] > 0.44


def test_a_box_at_the_goal_is_named() -> None:
    out = _report(_graph([("chair_0", "chair", (6.3, 2.0, 0.4), (0.5, 0.5, 0.8)),
                          ("bed_0", "bed", (0.8, 3.3, 0.3), (1.0, 1.2, 0.6))]), _grid(1.4))
    assert out["reachable"] is False and out["no_boxes"] is True
    assert [b["id"] for b in out["blocking"]] == ["chair_0"]  # not the bed across the room


def test_a_box_over_floor_the_grid_saw_free_does_not_close_the_doorway() -> None:
    """The planner drives on the grid: a box mapped across a doorway the scans saw open (too large, or
    up in the air) does not cut the way, as it did when every box blocked the floor."""
    out = _report(_graph([("washer_0", "washing machine", (4.1, 2.0, 1.3), (0.6, 0.6, 0.75))]), _grid(1.4))
    assert out["reachable"] is True


def test_a_doorway_narrower_than_the_base_needs_is_the_grid() -> None:
    out = _report(_graph(), _grid(0.8))
    assert out["reachable"] is False and out["no_boxes"] is False and out["no_room_limit"] is False
    assert 0.3 <= out["grid_clearance_m"] <= 0.45 < out["required_m"]


def test_a_room_left_out_of_the_graph_is_the_room_limit() -> None:
    out = _report(_graph(rooms=("left",)), _grid(1.4))
    assert out["reachable"] is False and out["no_room_limit"] is True


def test_nothing_to_say_without_a_graph_grid_or_pose() -> None:
    assert reach_report(None, _grid(1.4), START, GOAL, GroundingConfig(), PlannerConfig()) is None
    assert reach_report(_graph(), None, START, GOAL, GroundingConfig(), PlannerConfig()) is None
    assert reach_report(_graph(), _grid(1.4), None, GOAL, GroundingConfig(), PlannerConfig()) is None
