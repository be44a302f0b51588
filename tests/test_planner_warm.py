"""nodes/planner_warm.py: the planner node's warm-up plans one motion and leaves nothing a later command sees."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import REPO

GT = REPO / "logs" / "default.gt.yaml"


def _planner():
    from mapg_robot.config.app import load_config
    from mapg_robot.motion.planner import Planner

    cfg = load_config(None, environ={})
    return cfg, Planner.for_map(GT, cfg.planner, cfg.robot.base)


def _starts_near_obstacles(planner, k: int = 40) -> list[tuple[float, float, float]]:
    """Cell centres whose clearance is around the check radius: valid, too close but escapable, not escapable."""
    cm = planner.costmap
    rows, cols = np.nonzero(np.abs(cm.clearance_grid - planner.check_radius_m) < 0.35)
    pick = np.random.default_rng(5).choice(len(rows), size=min(k, len(rows)), replace=False)
    return [(cm.origin_xy[0] + (cols[i] + 0.5) * cm.resolution, cm.origin_xy[1] + (rows[i] + 0.5) * cm.resolution, 0.3)
            for i in pick]


def _decisions(planner, start):
    """What a command's plan decides before any sampling (so without OMPL's randomness): the start valid, its
    escape or the refusal ("too close to an obstacle"), its free region, a goal 0.6 m away admitted or
    snapped, and the same at the narrow margin."""
    from mapg_robot.motion.plan_types import GoalCandidate
    from mapg_robot.motion.planner import PlanningError

    out = []
    for p in (planner, planner.narrow):
        notes: list[str] = []
        try:
            sx, sy = p._free_start(start[0], start[1], notes)
        except PlanningError as exc:
            out.append((p.is_valid(*start[:2]), str(exc)))
            continue
        goal = GoalCandidate(start[0] + 0.6, start[1], 0.0, "goal")
        out.append((p.is_valid(*start[:2]), (sx, sy), p._label(sx, sy),
                    p._admit_goal(goal, (goal.x, goal.y, 0.0), p._label(sx, sy), notes), notes))
    return out


def test_the_warm_up_plans_one_motion_and_changes_nothing_a_later_command_sees():
    from mapg_robot.gridops import label8
    from mapg_robot.nodes.planner_warm import warm_up

    cfg, warmed = _planner()
    _, cold = _planner()
    cm = warmed.costmap
    grids = {k: getattr(cm, k).copy() for k in ("cells", "clearance_grid", "_padded")}
    attrs = {k: v for k, v in vars(warmed).items() if k != "_narrow"}
    starts = _starts_near_obstacles(warmed)
    before = [_decisions(cold, s) for s in starts]
    refused = [o for o in before if isinstance(o[0][1], str)]
    assert refused and any("too close to an obstacle" in o[0][1] for o in refused) and len(refused) < len(before)

    done = warm_up(warmed, cfg)
    assert done.get("ms") is not None and done["points"] > 1 and done["bytes"] > 0, done
    assert {k: v for k, v in vars(warmed).items() if k != "_narrow"} == attrs  # the same objects and values
    for k, a in grids.items():
        assert np.array_equal(getattr(cm, k), a)
    for (kind, radius), labels in cm._cache.items():  # its caches hold what a cold planner computes
        assert kind == "labels" and np.array_equal(labels, label8(cm.clearance_grid >= radius))
    assert [_decisions(warmed, s) for s in starts] == before


class _Broken:
    """A planner whose OMPL call fails with something other than a MapgError."""

    def __init__(self, planner):
        self.costmap, self.check_radius_m = planner.costmap, planner.check_radius_m

    def plan(self, *_a, **_k):
        raise RuntimeError("OMPL: something unexpected")


def test_an_unexpected_error_in_the_warm_up_is_reported_not_raised():
    """The warm-up runs on the planner node's worker: an exception there would kill the node before any command."""
    from mapg_robot.nodes.planner_warm import warm_up

    cfg, planner = _planner()
    done = warm_up(_Broken(planner), cfg)
    assert "RuntimeError" in done["skipped"] and "something unexpected" in done["skipped"] and "pair" in done


def test_a_costmap_without_two_free_cells_is_skipped():
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.planner import Planner
    from mapg_robot.nodes.planner_warm import warm_pair, warm_up

    cfg, _ = _planner()
    blocked = Planner(Costmap.from_array(np.full((20, 20), 100, np.int8), 0.05, (0.0, 0.0),
                                         **cfg.planner.costmap_kwargs()), cfg.planner, cfg.robot.base)
    assert warm_pair(blocked) is None
    assert "no two free cells" in warm_up(blocked, cfg)["skipped"]


@pytest.mark.parametrize("size", [40, 120])
def test_the_warm_pair_is_two_cells_of_one_free_region(size):
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.planner import Planner
    from mapg_robot.nodes.planner_warm import WARM_DISTANCE_M, warm_pair

    cfg, _ = _planner()
    grid = np.zeros((size, size), np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 100
    p = Planner(Costmap.from_array(grid, 0.05, (1.0, -2.0), **cfg.planner.costmap_kwargs()), cfg.planner, cfg.robot.base)
    pair = warm_pair(p)
    if pair is None:  # the room is narrower than the footprint: no free region
        assert not p.costmap.components(p.check_radius_m).any()
        return
    (sx, sy, _), (gx, gy, gyaw) = pair
    assert p.is_valid(sx, sy) and p.is_valid(gx, gy) and p._label(sx, sy) == p._label(gx, gy)
    cm = p.costmap
    labels = cm.components(p.check_radius_m)
    rows, cols = np.nonzero(labels == p._label(sx, sy))
    d = np.hypot(cm.origin_xy[0] + (cols + 0.5) * cm.resolution - sx, cm.origin_xy[1] + (rows + 0.5) * cm.resolution - sy)
    best = np.min(np.abs(d[d > 0] - WARM_DISTANCE_M))  # the region's cell nearest the warm distance
    assert abs(np.hypot(gx - sx, gy - sy) - WARM_DISTANCE_M) == pytest.approx(best, abs=1e-9)
    assert cm.clearance_grid.max() == pytest.approx(float(cm.clearance([(sx, sy)])[0]))  # from the most open cell
    assert gyaw == pytest.approx(np.arctan2(gy - sy, gx - sx))
