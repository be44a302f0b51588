"""Goal selection: refined peak, top-k separation, reachable navigation pose, object ranking.

Known answers use the MAPG paper's center distances (`CENTER`); the default surface convention
is tested in test_density.py and end to end in test_ground_pipeline.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.grounding.clauses import Clause
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.goals import nav_pose, peak, rank_objects, top_k
from mapg_robot.motion.costmap import required_clearance_m
from tests.test_density import CENTER, FRIDGE, RES, obj, open_space, ref, scene


def test_peak_is_refined_below_the_cell_size():
    f = obj("fridge_1", [5.013, 4.977, 0.9], [0.7, 0.7, 1.8], yaw=0.3)
    g = scene(f)
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("behind", ref("fridge"), distance_m=1.37), "fridge_1")], g)
    expect = np.array([5.013, 4.977]) - 1.37 * np.array([math.cos(0.3), math.sin(0.3)])
    p = peak(d)
    assert np.hypot(*(p.xyz[:2] - expect)) < 0.003
    raw = peak(d, refine=False)
    assert np.hypot(*(raw.xyz[:2] - expect)) <= math.sqrt(2) * RES  # the arg-max cell or a neighbour


def test_top_k_are_separated_and_sorted():
    g = scene(obj("chair_1", [3.0, 3.0, 0.45], [0.5, 0.5, 0.9]), obj("chair_2", [9.0, 8.0, 0.45], [0.5, 0.5, 0.9]))
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("near", ref("chair")), {"chair_1": 0.6, "chair_2": 0.4})], g,
                               open_space(g))
    ks = top_k(d, k=5, separation=0.5)
    assert len(ks) == 5
    scores = [k.log_density for k in ks]
    assert scores == sorted(scores, reverse=True) and ks[0].score == 1.0
    pts = np.array([k.xyz[:2] for k in ks])
    dists = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    assert dists[np.triu_indices(5, 1)].min() >= 0.5 - 1e-9
    assert np.allclose(ks[0].xyz, peak(d).xyz)
    assert len(top_k(d, k=3, separation=2.0)) == 3


def test_nav_pose_is_reachable_and_clear():
    table = obj("table_1", [6.0, 6.0, 0.375], [1.2, 0.8, 0.75], front=False)
    g = scene(table)
    # a wall with a gap splits the square; the robot starts west of it
    fs = open_space(g, walls=[(3.0, 3.2, 0.0, 5.0), (3.0, 3.2, 6.5, 12.0)])
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("on", ref("table")), "table_1")], g, fs)
    goal = peak(d).xyz
    robot = (1.0, 1.0, 0.0)
    nv = nav_pose(goal, fs, radius=0.44, robot_pose=robot, face_xy=table.center[:2])
    assert nv.reachable and nv.connected_to_robot
    need = required_clearance_m(0.44, PlannerConfig(), fs.resolution)  # footprint + inflation + check margin
    assert need == pytest.approx(0.44 + PlannerConfig().inflation_m + 0.5 * fs.resolution / math.sqrt(2))
    assert fs.costmap().clearance([(nv.x, nv.y)])[0] >= need and nv.clearance >= need
    labels, _ = fs.components(0.44)
    assert labels[fs.cell_of(nv.x, nv.y)] == labels[fs.cell_of(1.0, 1.0)]
    assert 0.4 + 0.44 <= np.hypot(nv.x - 6.0, nv.y - 6.0) < 0.6 + 0.44 + 0.2  # just beside the table
    assert nv.yaw == pytest.approx(math.atan2(goal[1] - nv.y, goal[0] - nv.x))


def test_nav_pose_at_a_free_goal_faces_the_anchor():
    g = scene(FRIDGE)
    fs = open_space(g)
    goal = np.array([7.0, 5.0, 0.9])
    nv = nav_pose(goal, fs, 0.44, robot_pose=(1.0, 1.0, 0.0), face_xy=FRIDGE.center[:2])
    assert (nv.x, nv.y) == (7.0, 5.0) and nv.distance_to_goal == 0.0
    assert nv.yaw == pytest.approx(math.pi)  # toward the fridge at (5, 5)


def test_nav_pose_unreachable_from_a_closed_room():
    g = scene(FRIDGE)
    fs = open_space(g, walls=[(3.0, 3.2, 0.0, 12.0)])  # no gap: the robot cannot get east
    nv = nav_pose((7.0, 5.0, 0.9), fs, 0.44, robot_pose=(1.0, 1.0, 0.0))
    assert nv.reachable and nv.connected_to_robot and nv.x < 3.0  # nearest cell on the robot's side ...
    assert nv.distance_to_goal > 4.0  # ... far away: the Verifier sees the goal is not reached
    boxed = open_space(g, walls=[(0.0, 12.0, 0.8, 0.9)])  # the robot sits in a strip too narrow for it
    nv = nav_pose((7.0, 5.0, 0.9), boxed, 0.44, robot_pose=(1.0, 0.4, 0.0))
    assert not nv.reachable and nv.connected_to_robot is False


def test_a_box_over_a_doorway_the_grid_saw_open_does_not_cut_the_way_but_no_pose_stands_in_it():
    """Reachability follows the grid the planner plans on; a box is where no pose may stand. A chair's
    box mapped across a 1.4 m doorway the scans saw open (as live object boxes can be: too large, in
    the air) used to close it: the room behind was 'cannot be reached'."""
    wall = [(3.0, 3.2, 0.0, 4.3), (3.0, 3.2, 5.7, 12.0)]  # a doorway y 4.3 .. 5.7
    chair = obj("chair_1", [3.1, 5.0, 0.45], [0.6, 0.6, 0.9])
    fs = open_space(scene(FRIDGE, chair), walls=wall)
    nv = nav_pose((7.0, 5.0, 0.9), fs, 0.44, robot_pose=(1.0, 1.0, 0.0))
    assert nv.reachable and nv.connected_to_robot and (nv.x, nv.y) == (7.0, 5.0)
    nv = nav_pose((3.1, 5.0, 0.45), fs, 0.44, robot_pose=(1.0, 1.0, 0.0))  # a goal on the chair itself
    assert nv.reachable and nv.distance_to_goal > 0.3 + 0.44  # the pose stands clear of the chair's box


def test_object_to_object_ranking():
    bed = obj("bed_1", [3.0, 5.0, 0.5], [2.0, 1.6, 1.0])  # front = map +x
    target = obj("chair_1", [5.0, 5.1, 0.45], [0.5, 0.5, 0.9])
    other = obj("plant_1", [5.0, 7.0, 0.4], [0.4, 0.4, 0.8], front=False)
    far = obj("lamp_1", [0.5, 0.5, 0.8], [0.3, 0.3, 1.6], front=False)
    g = scene(bed, target, other, far)
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("in_front_of", ref("bed"), distance_m=2.0), "bed_1")], g,
                               open_space(g))
    ranked = rank_objects(d, g, margin=0.25, top=2)
    assert [r.id for r in ranked][:1] == ["chair_1"]
    assert len(ranked) == 2 and ranked[0].score > ranked[1].score
    assert "bed_1" not in [r.id for r in rank_objects(d, g, top=0)]


def test_select_goals_and_summary():
    import json

    from mapg_robot.grounding.goals import select_goals

    g = scene(FRIDGE)
    fs = open_space(g)
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"),
                                               "fridge_1")], g, fs, robot_pose=(1.0, 1.0, 0.0))
    sel = select_goals(d, fs, k=3, robot_pose=(1.0, 1.0, 0.0))
    assert np.hypot(*(sel.goal.xyz[:2] - [7.0, 5.0])) < 0.005 and len(sel.waypoints) == 3
    assert sel.nav.reachable and np.hypot(sel.nav.x - 7.0, sel.nav.y - 5.0) < 0.01
    s = json.loads(json.dumps(d.summary()))
    assert s["frame"] == "intrinsic" and s["clauses"][0]["candidates"][0]["d0"] == 2.0
    assert select_goals(d, None).nav.note == "no free-space map"
