"""Spatial Agent densities: peaks where the kernels put them, cascading, mixtures, free space.

The known answers are the MAPG paper's formulas, distances from the anchor's center: `ground`
uses `CENTER` unless a test passes its own config. The default convention (distances from the
anchor's box surface, design.md section 3) is tested with `SpatialConfig()` explicitly."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent, SpatialError
from mapg_robot.grounding.frames import AnchorGeom
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.goals import peak
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph

REPO = Path(__file__).resolve().parent.parent
RES = 0.05
#: The paper's protocol (‖x − t_o‖); the default is "surface".
CENTER = SpatialConfig(distance_from="center")


def ref(head: str) -> Referent:
    return Referent(f"the {head}", head)


def obj(oid, center, size, yaw=0.0, front=True) -> ObjectNode:
    return ObjectNode(oid, {oid.rsplit("_", 1)[0].replace("_", " "): 1.0}, center, size, yaw, front)


def scene(*objects: ObjectNode, rooms: tuple[RoomNode, ...] = ()) -> SceneGraph:
    g = SceneGraph()
    for o in objects:
        g.add_object(o)
    for r in rooms:
        g.add_room(r)
    return g


def open_space(g: SceneGraph, size: float = 12.0, walls: list[tuple[float, float, float, float]] = ()) -> FreeSpace:
    """A known, empty square [0, size]^2 with optional wall rectangles (x0, x1, y0, y1), plus the graph's boxes."""
    n = int(round(size / RES))
    occ = np.zeros((n, n), bool)
    xs = (np.arange(n) + 0.5) * RES
    for x0, x1, y0, y1 in walls:
        occ[np.ix_((xs >= y0) & (xs <= y1), (xs >= x0) & (xs <= x1))] = True
    objs = [AnchorGeom.from_object(o) for o in g.objects.values()]
    return FreeSpace.from_masks((0.0, 0.0), RES, occ, np.ones_like(occ), objs)


FRIDGE = obj("fridge_1", [5.0, 5.0, 0.9], [0.7, 0.7, 1.8], yaw=math.pi / 2)  # front faces map +y


def ground(g, *rcs, fs=None, pose=None, cfg=None, **kw):
    return SpatialAgent(cfg or CENTER).density(list(rcs), g, fs, robot_pose=pose, **kw)


def test_two_m_right_of_the_fridge_intrinsic():
    g = scene(FRIDGE)
    d = ground(g, ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"), "fridge_1"))
    p = peak(d)
    # yaw pi/2: the fridge's right is map +x
    assert np.hypot(*(p.xyz[:2] - [7.0, 5.0])) < RES
    assert np.hypot(*(p.xyz[:2] - [7.0, 5.0])) < 0.005  # sub-cell refinement
    assert p.xyz[2] == pytest.approx(0.9)  # horizontal predicates: the anchor's center height
    rep = d.clauses[0]
    assert rep.frame == "intrinsic" and rep.candidates[0]["d0"] == 2.0
    assert rep.candidates[0]["sigma_m"] == pytest.approx(0.2) and rep.candidates[0]["kappa"] == 8.0
    assert set(d.components[0]) == {"metric", "spatial"}
    assert math.isclose(float(np.logaddexp.reduce(d.log_density.ravel().astype(float))), 0.0, abs_tol=1e-4)


def test_right_of_relative_uses_the_viewer():
    g = scene(FRIDGE)
    # viewer west of the fridge looking +x: the viewer's right is map -y
    d = ground(g, ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0), "fridge_1"), pose=(1.0, 5.0, 0.0))
    p = peak(d)
    assert np.hypot(*(p.xyz[:2] - [5.0, 3.0])) < RES
    assert d.clauses[0].frame == "relative"


def test_default_offset_is_one_metre_beyond_the_box():
    g = scene(FRIDGE)
    d = ground(g, ResolvedClause(Clause("in_front_of", ref("fridge")), "fridge_1"))
    p = peak(d)
    assert np.hypot(*(p.xyz[:2] - [5.0, 5.0 + 0.35 + 1.0])) < RES
    assert d.clauses[0].frame == "intrinsic"


def test_surface_distance_convention_is_the_default():
    g = scene(FRIDGE)
    cfg = SpatialConfig()
    assert cfg.distance_from == "surface"
    d = ground(g, ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"), "fridge_1"),
               cfg=cfg)
    assert np.hypot(*(peak(d).xyz[:2] - [5.0 + 0.35 + 2.0, 5.0])) < RES
    assert d.clauses[0].candidates[0]["distance_from"] == "surface"
    up = ground(g, ResolvedClause(Clause("above", ref("fridge"), distance_m=0.5), "fridge_1"), cfg=cfg)
    assert peak(up).xyz[2] == pytest.approx(1.8 + 0.5)  # from the top face


def test_between_is_the_midpoint():
    g = scene(obj("bathtub_1", [2.0, 2.0, 0.3], [1.6, 0.7, 0.6]), obj("toilet_1", [5.0, 3.0, 0.4], [0.4, 0.7, 0.8]))
    d = ground(g, ResolvedClause(Clause("between", ref("bathtub"), ref("toilet")), "bathtub_1", "toilet_1"))
    p = peak(d)
    assert np.hypot(*(p.xyz[:2] - [3.5, 2.5])) < RES
    assert p.xyz[2] == pytest.approx(0.35)


def test_on_puts_the_goal_on_the_top_surface():
    table = obj("table_1", [4.0, 4.0, 0.375], [1.2, 0.8, 0.75], front=False)
    g = scene(table)
    d = ground(g, ResolvedClause(Clause("on", ref("table")), "table_1"), fs=open_space(g))
    p = peak(d)
    assert p.xyz[2] == pytest.approx(0.75)
    assert np.hypot(*(p.xyz[:2] - [4.0, 4.0])) < RES  # inside the footprint (furniture is no obstacle here)
    assert d.free_mass > 0.99


def test_above_and_below_sign():
    lamp = obj("lamp_1", [3.0, 3.0, 1.5], [0.3, 0.3, 0.4], front=False)
    g = scene(lamp)
    up = peak(ground(g, ResolvedClause(Clause("above", ref("lamp"), distance_m=1.0), "lamp_1")))
    down = peak(ground(g, ResolvedClause(Clause("below", ref("lamp"), distance_m=1.0), "lamp_1")))
    assert up.xyz[2] == pytest.approx(2.5) and down.xyz[2] == pytest.approx(0.5)
    assert np.hypot(*(up.xyz[:2] - [3.0, 3.0])) < RES and np.hypot(*(down.xyz[:2] - [3.0, 3.0])) < RES
    surf = ground(g, ResolvedClause(Clause("above", ref("lamp"), distance_m=1.0), "lamp_1"),
                  cfg=SpatialConfig(distance_from="surface"))
    assert peak(surf).xyz[2] == pytest.approx(1.7 + 1.0)
    floor = peak(ground(g, ResolvedClause(Clause("below", ref("lamp"), distance_m=3.0), "lamp_1")))
    assert floor.xyz[2] == pytest.approx(0.0)  # never below the floor


def test_below_a_stacked_object_may_use_its_support():
    stand = obj("nightstand_1", [3.0, 3.0, 0.3], [0.4, 0.4, 0.6], front=False)
    lamp = obj("lamp_1", [3.0, 3.0, 0.8], [0.2, 0.2, 0.4], front=False)
    g = scene(stand, lamp)
    d = ground(g, ResolvedClause(Clause("below", ref("lamp"), distance_m=0.5), "lamp_1"), fs=open_space(g))
    p = peak(d)
    assert np.hypot(*(p.xyz[:2] - [3.0, 3.0])) < RES and p.xyz[2] == pytest.approx(0.3)


def test_goal_inside_furniture_is_impossible():
    g = scene(FRIDGE, obj("cabinet_1", [7.0, 5.0, 0.5], [1.0, 1.0, 1.0], front=False))
    fs = open_space(g)
    d = ground(g, ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"), "fridge_1"),
               fs=fs)
    p = peak(d)
    cab = AnchorGeom.from_object(g.objects["cabinet_1"])
    r, c = d.cell_index(7.0, 5.0)
    assert np.isneginf(d.log_density[r, c])
    assert fs.is_free_xy(*p.xyz[:2])
    from mapg_robot.grounding.kernels import box_surface_distance
    assert box_surface_distance(p.xyz[:1], p.xyz[1:2], cab)[0] > 0
    assert np.hypot(*(p.xyz[:2] - [7.0, 5.0])) < 0.9  # the nearest free part of the kernel
    assert 0.0 < d.free_mass < 0.9


def test_mixture_over_two_anchors_keeps_the_belief():
    g = scene(obj("chair_1", [3.0, 3.0, 0.45], [0.5, 0.5, 0.9]), obj("chair_2", [9.0, 8.0, 0.45], [0.5, 0.5, 0.9]))
    d = ground(g, ResolvedClause(Clause("in_front_of", ref("chair"), distance_m=1.0),
                                 {"chair_1": 0.7, "chair_2": 0.3}), fs=open_space(g))
    p = d.prob()
    xs, ys = d.xs, d.ys
    near1 = (np.hypot(xs[None, :] - 4.0, ys[:, None] - 3.0) < 1.5)
    near2 = (np.hypot(xs[None, :] - 10.0, ys[:, None] - 8.0) < 1.5)
    assert p[near1].sum() == pytest.approx(0.7, abs=0.02)
    assert p[near2].sum() == pytest.approx(0.3, abs=0.02)
    assert np.hypot(*(peak(d).xyz[:2] - [4.0, 3.0])) < RES
    post = dict(d.anchor_posterior(0))
    assert post["chair_1"] == pytest.approx(0.7, abs=0.02)


def test_mixture_prunes_negligible_candidates():
    g = scene(obj("chair_1", [3.0, 3.0, 0.45], [0.5, 0.5, 0.9]), obj("chair_2", [9.0, 8.0, 0.45], [0.5, 0.5, 0.9]))
    d = ground(g, ResolvedClause(Clause("near", ref("chair")), {"chair_1": 1.0, "chair_2": 1e-6}))
    assert [c["anchor_id"] for c in d.clauses[0].candidates] == ["chair_1"] and d.clauses[0].pruned == ["chair_2"]


def test_cascading_adds_log_likelihoods():
    sink = obj("sink_1", [3.0, 6.0, 0.45], [0.6, 0.6, 0.9], front=False)
    g = scene(FRIDGE, sink)
    a = ResolvedClause(Clause("left_of", ref("fridge"), distance_m=2.0, frame="intrinsic"), "fridge_1")
    b = ResolvedClause(Clause("near", ref("sink")), "sink_1")
    d = ground(g, a, b)
    diff = d.log_likelihood - d.clause_logs[0] - d.clause_logs[1]
    fin = np.isfinite(diff)
    assert np.ptp(diff[fin]) < 1e-3  # composed = sum of the clause log-likelihoods + a constant
    p = peak(d)
    # between the two readings: ~2 m left of the fridge (map -x) and ~0.5 m beyond the sink box
    assert 2.7 < p.xyz[0] < 3.4 and 4.8 < p.xyz[1] < 5.9


def test_in_room_and_towards():
    kitchen = RoomNode("kitchen_1", "kitchen", [[6, 0], [12, 0], [12, 6], [6, 6]])
    tv = obj("tv_1", [2.0, 3.0, 0.8], [0.1, 1.2, 0.7])
    g = scene(tv, rooms=(kitchen,))
    d = ground(g, ResolvedClause(Clause("in", ref("kitchen")), "kitchen_1"))
    p = peak(d)
    assert kitchen.contains(p.xyz[None, :2])[0] and np.hypot(*(p.xyz[:2] - [9.0, 3.0])) < RES
    d = ground(g, ResolvedClause(Clause("towards", ref("tv"), ref("kitchen"), distance_m=2.0), "tv_1", "kitchen_1"))
    assert np.hypot(*(peak(d).xyz[:2] - [4.0, 3.0])) < RES
    d = ground(g, ResolvedClause(Clause("away_from", ref("tv"), ref("kitchen"), distance_m=1.5), "tv_1", "kitchen_1"))
    assert np.hypot(*(peak(d).xyz[:2] - [0.5, 3.0])) < RES


def test_compass_clause():
    g = scene(FRIDGE)
    d = ground(g, ResolvedClause(Clause("north_of", ref("fridge"), distance_m=1.5), "fridge_1"))
    assert np.hypot(*(peak(d).xyz[:2] - [5.0, 6.5])) < RES and d.frame == "absolute"


def test_near_tie_break_prefers_the_front():
    g = scene(FRIDGE)
    d = ground(g, ResolvedClause(Clause("near", ref("fridge")), "fridge_1"))
    p = peak(d)
    assert p.xyz[1] > 5.6 and abs(p.xyz[0] - 5.0) < 0.1  # 0.5 m in front of the door
    assert "tiebreak" in d.components[0]


def test_rooms_as_free_space_without_occupancy():
    kitchen = RoomNode("kitchen_1", "kitchen", [[0, 0], [6, 0], [6, 4], [0, 4]])
    g = scene(obj("island_1", [3.0, 2.0, 0.45], [1.5, 0.8, 0.9], front=False), rooms=(kitchen,))
    fs = FreeSpace.for_graph(g)
    assert fs.source == "rooms"
    assert not fs.is_free_xy(3.0, 2.0) and fs.is_free_xy(1.0, 1.0) and not fs.is_free_xy(7.0, 1.0)


def test_errors_are_clear():
    g = scene(FRIDGE)
    with pytest.raises(SpatialError, match="not an object or room"):
        ground(g, ResolvedClause(Clause("near", ref("sofa")), "sofa_9"))
    with pytest.raises(SpatialError, match="empty"):
        ground(g, ResolvedClause(Clause("near", ref("fridge")), {}))
    with pytest.raises(SpatialError, match="two referents"):
        ground(g, ResolvedClause(Clause("between", ref("fridge")), "fridge_1"))


def test_plain_clauses_with_beliefs_by_referent():
    g = scene(FRIDGE)
    d = ground(g, Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"),
               beliefs={"the fridge": {"fridge_1": 1.0}})
    assert np.hypot(*(peak(d).xyz[:2] - [7.0, 5.0])) < RES


def test_ground_truth_scene_and_pgm_orientation():
    from mapg_robot.scenegraph.groundtruth import from_groundtruth

    g = from_groundtruth(REPO / "logs" / "default.gt.json")
    fs = FreeSpace.for_graph(g)
    bare = FreeSpace.from_pgm(REPO / "logs" / "default.gt.pgm", g.occupancy.resolution, g.occupancy.origin_xy)
    for oid in ("bed_1", "sofa_1", "fridge_1", "bathtub_1"):  # furniture is occupied in the raw PGM
        r, c = bare.cell_of(*g.objects[oid].center[:2])
        assert not bare.free[r, c] and bare.known[r, c]
    import json
    start = json.loads((REPO / "logs" / "default.gt.json").read_text())["trajectory"][0]
    assert bare.is_free_xy(start[1], start[2])
    f = g.objects["fridge_1"]
    d = SpatialAgent(CENTER).density([ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0,
                                                            frame="intrinsic"), "fridge_1")], g, fs)
    expect = f.center[:2] + 2.0 * np.array([math.sin(f.yaw), -math.cos(f.yaw)])
    assert np.hypot(*(peak(d).xyz[:2] - expect)) < RES


def test_ros_occupancy_grid_rows_start_at_lowest_y():
    data = np.zeros((40, 60), np.int8)  # 2 m (y) x 3 m (x) at 5 cm
    data[:4, :] = 100  # the first rows: the lowest y
    data[:, -2:] = -1
    fs = FreeSpace.from_occupancy(data, 0.05, (-1.0, -1.0))
    assert not fs.is_free_xy(0.0, -0.95) and fs.is_free_xy(0.0, 0.9)
    assert not fs.known[fs.cell_of(1.98, 0.0)] and fs.structure[fs.cell_of(0.0, -0.95)]


def test_free_space_at_another_resolution():
    g = scene(FRIDGE, obj("cabinet_1", [7.0, 5.0, 0.5], [1.0, 1.0, 1.0], front=False))
    n = 60
    fs = FreeSpace.from_masks((0.0, 0.0), 0.2, np.zeros((n, n), bool), np.ones((n, n), bool),
                              [AnchorGeom.from_object(o) for o in g.objects.values()])
    d = ground(g, ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0, frame="intrinsic"), "fridge_1"),
               fs=fs)
    assert d.resolution == RES and fs.is_free_xy(*peak(d).xyz[:2])
    assert np.isneginf(d.log_density[d.cell_index(7.0, 5.0)])


def test_clause_loglik_scores_points_for_relational_modifiers():
    door = obj("door_1", [2.0, 2.0, 1.0], [0.05, 0.9, 2.0], front=False)
    g = scene(door)
    agent = SpatialAgent()
    rc = ResolvedClause(Clause("near", ref("door")), "door_1")
    s = agent.clause_loglik(rc, g, np.array([[2.6, 2.0], [5.0, 5.0], [9.0, 2.0]]))
    assert s[0] > s[1] > s[2] and s[0] > -1.0


def test_directional_default_beyond_a_room():
    kitchen = RoomNode("kitchen_1", "kitchen", [[0, 0], [4, 0], [4, 3], [0, 3]])
    g = scene(rooms=(kitchen,))
    d = ground(g, ResolvedClause(Clause("east_of", ref("kitchen")), "kitchen_1"))
    assert np.hypot(*(peak(d).xyz[:2] - [5.0, 1.5])) < RES and peak(d).xyz[2] == 0.0


def test_goal_height_comes_from_the_clause_that_fixes_the_point():
    """'in the kitchen, 1 m in front of the table': the room clause comes first, but the goal sits at
    the table's center height (design notes §3), not on the room's floor."""
    table = obj("table_1", [5.0, 5.0, 0.375], [1.2, 0.8, 0.75], yaw=0.0)
    kitchen = RoomNode("kitchen_1", "kitchen", np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]))
    g = scene(table, rooms=(kitchen,))
    d = ground(g, ResolvedClause(Clause("in", ref("kitchen")), "kitchen_1"),
               ResolvedClause(Clause("in_front_of", ref("table"), distance_m=1.0, frame="intrinsic"), "table_1"),
               fs=open_space(g))
    p = peak(d)
    assert p.xyz[0] == pytest.approx(6.0, abs=0.06) and p.xyz[1] == pytest.approx(5.0, abs=0.06)
    assert p.xyz[2] == pytest.approx(0.375, abs=1e-6)


def test_coarse_to_fine_window_keeps_the_density():
    """Three far-apart chairs (a 14 m x 14 m window): the focused density has the full window's peak,
    anchor posteriors and relative values, on a fraction of the cells."""
    from mapg_robot.grounding import focus as D

    chairs = [obj(f"chair_{i}", c, [0.5, 0.5, 0.9]) for i, c in enumerate(([2.0, 2.0, 0.45], [14.0, 3.0, 0.45],
                                                                           [8.0, 14.0, 0.45]), 1)]
    sink = obj("sink_1", [3.0, 4.5, 0.45], [0.6, 0.6, 0.9], front=False)
    g = scene(*chairs, sink)
    rcs = [ResolvedClause(Clause("in_front_of", ref("chair"), distance_m=1.5, frame="intrinsic"),
                          {"chair_1": 0.5, "chair_2": 0.3, "chair_3": 0.2}),
           ResolvedClause(Clause("near", ref("sink")), "sink_1")]
    d = ground(g, *rcs)
    assert "focus_from_cells" in d.timings_ms and d.timings_ms["cells"] < 0.3 * d.timings_ms["focus_from_cells"]
    full = ground(g, *rcs, bounds=(0.0, 16.0, 0.0, 16.0))
    assert np.hypot(*(peak(d).xyz[:2] - peak(full).xyz[:2])) < 1e-3
    post, post_full = dict(d.anchor_posterior(0)), dict(full.anchor_posterior(0))
    assert post["chair_1"] == pytest.approx(post_full["chair_1"], abs=1e-3)
    r, c = d.cell_index(*peak(d).xyz[:2])
    rf, cf = full.cell_index(*peak(d).xyz[:2])
    near_peak = d.log_likelihood[r, c] - d.log_likelihood.max()
    assert near_peak == pytest.approx(full.log_likelihood[rf, cf] - full.log_likelihood.max(), abs=1e-3)
    assert D.FOCUS_FACTOR > 1


def test_a_retry_reusing_the_first_attempts_coarse_grids_gives_the_same_density():
    """A corrective retry (the other frame of clause 0) with `reuse=` the first density: the unchanged
    clause's coarse grids are taken, and every grid is bit for bit the one computed from scratch."""
    import dataclasses

    chairs = [obj(f"chair_{i}", c, [0.5, 0.5, 0.9], yaw=0.3 * i) for i, c in enumerate(([2.0, 2.0, 0.45],
                                                                                     [14.0, 3.0, 0.45],
                                                                                     [8.0, 14.0, 0.45]), 1)]
    sinks = [obj(f"sink_{i}", c, [0.6, 0.6, 0.9], front=False) for i, c in enumerate(([3.0, 4.5, 0.45],
                                                                                    [12.0, 5.0, 0.45]), 1)]
    g = scene(*chairs, *sinks)
    first = [ResolvedClause(Clause("in_front_of", ref("chair"), distance_m=1.5),
                            {"chair_1": 0.5, "chair_2": 0.3, "chair_3": 0.2}),
             ResolvedClause(Clause("at_distance", ref("sink"), distance_m=1.2), {"sink_1": 0.6, "sink_2": 0.4})]
    agent, pose = SpatialAgent(), (6.0, 8.0, 0.0)
    d1 = agent.density(first, g, None, pose)
    assert d1.coarse is not None
    retry = [dataclasses.replace(first[0], clause=dataclasses.replace(first[0].clause, frame="relative")), first[1]]
    calls = []
    orig = agent._clause_logs
    agent._clause_logs = lambda specs, *a, **k: (calls.append(len(specs)), orig(specs, *a, **k))[1]
    reused = agent.density(retry, g, None, pose, reuse=d1)
    assert calls[0] == 1  # coarse: only the changed clause evaluated
    agent._clause_logs = orig
    fresh = agent.density(retry, g, None, pose)
    for a, b in [(reused.log_density, fresh.log_density), (reused.log_likelihood, fresh.log_likelihood),
                 *zip(reused.clause_logs, fresh.clause_logs)]:
        np.testing.assert_array_equal(a, b)
    assert reused.summary()["clauses"] == fresh.summary()["clauses"]
    np.testing.assert_array_equal(peak(reused).xyz, peak(fresh).xyz)
