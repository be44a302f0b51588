"""Looks (mapping/new_space.py): scans between keyframes that see floor no keyframe did go into the grid.

Known answers on a hand-made room for the coarse record of covered floor, then the default log's first
40 s mapped with looks on and off: the pose graph is the same, the grid with looks knows more, and what
it adds is true free space by the log's ground-truth map.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.config.pose_graph import KeyframeConfig
from mapg_robot.mapping.new_space import NewSpace
from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"


def _se2(x: float, y: float, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = x, y
    return T


def _scan(T_odom_base: np.ndarray, walls) -> np.ndarray:
    """(N, 3) returns in base_link of 720 beams from the base against axis-aligned wall segments
    ((x0, y0, x1, y1) in odom, each horizontal or vertical)."""
    o = T_odom_base[:2, 3]
    yaw = math.atan2(T_odom_base[1, 0], T_odom_base[0, 0])
    pts = []
    for a in np.linspace(-math.pi, math.pi, 720, endpoint=False):
        d = np.array([math.cos(a + yaw), math.sin(a + yaw)])
        best = np.inf
        for x0, y0, x1, y1 in walls:
            if x0 == x1 and abs(d[0]) > 1e-9:
                t = (x0 - o[0]) / d[0]
                y = o[1] + t * d[1]
                if t > 0 and min(y0, y1) <= y <= max(y0, y1):
                    best = min(best, t)
            elif y0 == y1 and abs(d[1]) > 1e-9:
                t = (y0 - o[1]) / d[1]
                x = o[0] + t * d[0]
                if t > 0 and min(x0, x1) <= x <= max(x0, x1):
                    best = min(best, t)
        if np.isfinite(best):
            pts.append([best * math.cos(a), best * math.sin(a), 0.0])
    return np.array(pts)


# A 4 x 4 m room (0..4, 0..4) with a 0.8 m door in its east wall to a second 2 x 2 m room (4..6, 1..3).
_ROOM = [(0, 0, 4, 0), (0, 4, 4, 4), (0, 0, 0, 4), (4, 0, 4, 1.6), (4, 2.4, 4, 4)]
_ANNEX = [(4, 1, 6, 1), (4, 3, 6, 3), (6, 1, 6, 3), (4, 1, 4, 1.6), (4, 2.4, 4, 3)]


def test_the_record_tells_new_floor_from_floor_already_covered():
    space = NewSpace(KeyframeConfig())
    walls = _ROOM + _ANNEX
    T0 = _se2(1.0, 2.0)
    space.mark(T0, _scan(T0, walls))
    assert not space.due(_se2(1.05, 2.0))  # 5 cm on: not worth a check
    T1 = _se2(1.2, 2.0)
    assert space.due(T1)
    assert space.new_area_m2(T1, _scan(T1, walls)) < 0.25  # the same room, a little further on
    # In the doorway the annex opens up: about its 2 x 2 m (minus what the first view saw through
    # the door), counted in 0.2 m cells.
    T2 = _se2(3.9, 2.0)
    new = space.new_area_m2(T2, _scan(T2, walls))
    assert 1.5 < new < 4.5
    space.mark(T2, _scan(T2, walls))
    assert space.new_area_m2(T2, _scan(T2, walls)) == 0.0  # marked: nothing new from the same spot
    assert not space.due(_se2(3.9, 2.0, math.radians(3)))  # a 3 degree turn: not yet
    assert space.due(_se2(3.9, 2.0, math.radians(6)))


def test_rays_count_only_up_to_the_look_range():
    space = NewSpace(KeyframeConfig(look_range_m=2.0))
    T = _se2(0.0, 0.0)
    far = np.array([[10.0, 0.0, 0.0]])
    space.mark(T, far)
    assert space.covered.sum() <= int(2.0 / 0.2) + 2  # the first 2 m of the ray, not its 10 m
    assert space.new_area_m2(T, np.array([[0.0, 10.0, 0.0]])) == pytest.approx(11 * 0.04, abs=0.05)


def _map_prefix(look_area_m2: float, seconds: float = 40.0):
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.sim.world import build_world

    cfg = load_config(None, environ={})
    pg = cfg.mapping.pose_graph
    kcfg = pg.keyframes.model_copy(update={"look_new_area_m2": look_area_m2})
    mapping = cfg.mapping.model_copy(update={
        "start_pose": tuple(build_world(7).start_xy_yaw),  # the default log's world: map = world frame
        "pose_graph": pg.model_copy(update={"keyframes": kcfg})})
    cfg = cfg.model_copy(update={"mapping": mapping})
    mp = Mapper(cfg, load_calibration(cfg.robot.id))
    t0 = None
    for m in read_messages(LOG):
        t0 = m.log_time_ns if t0 is None else t0
        if m.log_time_ns - t0 > seconds * 1e9:
            break
        if not mp.ignores(m.topic):
            mp.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
    return mp


def _wall_sections(view, walls: np.ndarray) -> np.ndarray:
    """(M,) bool per cross-section of each wall box, a cell apart along its length: whether an
    occupied cell blocks it (the wall's thickness and a cell beyond each face)."""
    res = view.resolution
    out = []
    for x0, y0, x1, y1 in walls:
        along_x = (x1 - x0) >= (y1 - y0)
        lo, hi = (x0, x1) if along_x else (y0, y1)
        a0, a1 = (y0, y1) if along_x else (x0, x1)
        across = np.arange(a0 - res, a1 + res + 1e-9, res / 2)
        for t in np.arange(lo + res, hi - res, res):
            xy = np.column_stack([np.full_like(across, t), across] if along_x else [across, np.full_like(across, t)])
            r, c = view.cells_of(xy)
            ok = (r >= 0) & (r < view.grid.shape[0]) & (c >= 0) & (c < view.grid.shape[1])
            out.append(bool(ok.all() and (view.grid[r, c] == 100).any()))
    return np.array(out)


@pytest.fixture(scope="module")
def with_and_without():
    return _map_prefix(KeyframeConfig().look_new_area_m2), _map_prefix(0.0)


def test_looks_leave_the_pose_graph_alone(with_and_without):
    on, off = with_and_without
    assert on.stats.looks > 0 and off.stats.looks == 0 and on.stats.looks_refused == 0
    a, b = on.pose_graph.trajectory()[1], off.pose_graph.trajectory()[1]
    assert a.shape == b.shape and np.array_equal(a, b)


def test_looks_add_true_free_space(with_and_without):
    from mapg_robot.mapping.occupancy import load_map

    on, off = with_and_without
    g_on, g_off = on.occupancy.view(depth=False), off.occupancy.view(depth=False)
    # the same cells (a look may grow the grid: compare on the keyframe grid's extent)
    (r0,), (c0,) = g_on.cells_of(np.asarray(g_off.origin_xy)[None, :] + 0.5 * g_off.resolution)
    H, W = g_off.grid.shape
    sub = g_on.grid[r0:r0 + H, c0:c0 + W]
    added_free = (sub == 0) & (g_off.grid == -1)
    assert added_free.sum() * g_off.resolution**2 > 0.5  # m² the keyframes alone left unknown
    known_gain = int((sub != -1).sum() - (g_off.grid != -1).sum())  # less: hits and misses that now cancel
    assert known_gain * g_off.resolution**2 > 0.5
    from scipy import ndimage

    from mapg_robot.sim.world import build_world

    walls = np.array(build_world(7).layout.walls, dtype=float)  # (x0, y0, x1, y1): full height
    sections_off, sections_on = _wall_sections(g_off, walls), _wall_sections(g_on, walls)
    assert sections_off.sum() > 200
    assert sections_on[sections_off].all()  # no look opened a wall the keyframes had closed
    gt = load_map(REPO / "logs" / "default.gt.yaml")
    to_wall = ndimage.distance_transform_edt(gt.grid != 100) * gt.resolution
    rc = np.argwhere((sub == 100) & (g_off.grid != 100))
    xy = (rc[:, ::-1] + 0.5) * g_off.resolution + np.asarray(g_off.origin_xy)
    r, c = gt.cells_of(xy)
    assert len(rc) and (to_wall[r, c] <= 0.1).all()  # new obstacle cells are real obstacles


def test_a_look_fills_only_unobserved_cells_and_a_later_hit_outweighs_it():
    from mapg_robot.mapping.occupancy import OccupancyGridMap

    occ = OccupancyGridMap(0.1, origin_xy=(0.0, 0.0), shape=(20, 40))
    I = np.eye(4)
    occ.add_keyframe(0, I, np.array([[1.0, 1.05]]), (0.05, 1.05, 0.0))  # a ray along row 10 to a wall at x = 1
    before = occ.log_odds.copy()
    assert before[10, 10] > 0 and before[10, 5] < 0
    # a look whose ray runs through that wall cell and on along row 10 to a new return at x = 3
    occ.add_keyframe(0, I, np.array([[3.0, 1.05]]), (0.05, 1.05, 0.0), fill_unknown=True)
    L = occ.log_odds
    assert L[10, 10] == before[10, 10] and L[10, 5] == before[10, 5]  # observed cells keep their evidence
    assert occ.grid()[10, 20] == 0 and occ.grid()[10, 30] == 100  # the unobserved ray is filled in
    occ.add_keyframe(1, I, np.array([[2.0, 1.05]]), (1.55, 1.05, 0.0))  # a later keyframe hits x = 2
    assert occ.grid()[10, 20] == 100
    occ.rebuild({0: I, 1: I})  # the same evidence after re-optimisation
    assert occ.grid()[10, 20] == 100 and occ.grid()[10, 10] == 100


def test_a_look_needs_the_wheels_to_confirm_the_front_end():
    from mapg_robot.mapping.new_space import wheels_agree

    T = _se2(0.40, 0.05, math.radians(10))

    assert wheels_agree(T, _se2(0.41, 0.04, math.radians(9)))  # a centimetre and a degree apart
    assert not wheels_agree(T, _se2(0.40, 0.40, math.radians(10)))  # 0.35 m apart: a wrong step
    assert not wheels_agree(T, _se2(0.40, 0.05, math.radians(14)))  # 4 degrees apart
    assert wheels_agree(T, None, has_wheels=False)  # a robot without wheel odometry: nothing to check against
    assert not wheels_agree(T, None, has_wheels=True)  # a gap in the wheels of one that has them: no look


def test_a_rebuild_puts_looks_in_after_their_keyframes_footprint_as_they_came():
    """A look fills only cells with no evidence, so it must come after its keyframe's scans and swept
    footprint in a rebuild too, as it did live: else a cell on the path behind the robot changes at
    every re-optimisation (and the final map differs from the live one)."""
    from mapg_robot.mapping.occupancy import OccupancyGridMap

    occ = OccupancyGridMap(0.05, origin_xy=(-2.0, -1.0), shape=(40, 80))
    I = np.eye(4)
    occ.add_keyframe(1, I, np.array([[1.5, 0.0]]), (0.0, 0.0, 0.0))  # the keyframe looks ahead (+x)
    occ.add_footprint(1, np.column_stack([np.linspace(-0.5, 0.0, 11), np.zeros(11)]), 0.2)  # the path behind it
    occ.add_keyframe(1, I, np.array([[-0.3, 0.0]]), (0.0, 0.0, 0.0), fill_unknown=True)  # a look's return on it
    r, c = 20, int(np.floor((-0.325 + 2.0) / 0.05))
    live = (occ.grid(depth=False)[r, c], float(occ.log_odds[r, c]))
    occ.rebuild({1: I})
    assert live[0] == 0 and (occ.grid(depth=False)[r, c], float(occ.log_odds[r, c])) == live
