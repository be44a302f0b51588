"""The planner node's warm-up: one short motion planned on its first costmap, never published.

The first command after start paid for what only the first plan does: importing OMPL and ruckig,
OMPL's first allocations, the costmap's connected components at the planner's radius
(`Costmap.components`, cached per costmap), the narrow-passage planner. On `mapg bench motion`'s latency run
that made the first command 60-80 ms slower than the rest. `warm_up` does the same work once, on
the worker, as soon as the first costmap is in: a plan between the costmap's most open cell and a
cell of the same free region about `WARM_DISTANCE_M` away, its trajectory (narrow or not, as the
planner chose) and its CDR (nodes/trajectory_cdr.py). Nothing is published and no state of the node
changes; with `planner.seed` set every plan re-seeds OMPL, so later plans are the same.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)
WARM_DISTANCE_M = 0.8


def warm_pair(planner) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """(start, goal) x, y, yaw in the map: the costmap's most open cell centre and the cell of its free
    region (at the planner's check radius) whose distance from it is nearest WARM_DISTANCE_M; None when
    the costmap has no such two cells."""
    cm = planner.costmap
    labels = cm.components(planner.check_radius_m)
    clear = np.where(labels > 0, cm.clearance_grid, -np.inf)
    r0, c0 = np.unravel_index(int(np.argmax(clear)), clear.shape)
    if not np.isfinite(clear[r0, c0]):
        return None
    rows, cols = np.nonzero(labels == labels[r0, c0])
    d = np.hypot(rows - r0, cols - c0) * cm.resolution
    d[d == 0] = np.inf  # another cell than the start
    k = int(np.argmin(np.abs(d - WARM_DISTANCE_M)))
    if not np.isfinite(d[k]):
        return None
    centre = lambda r, c: (cm.origin_xy[0] + (c + 0.5) * cm.resolution,  # noqa: E731
                           cm.origin_xy[1] + (r + 0.5) * cm.resolution)
    (sx, sy), (gx, gy) = centre(r0, c0), centre(rows[k], cols[k])
    return (float(sx), float(sy), 0.0), (float(gx), float(gy), float(np.arctan2(gy - sy, gx - sx)))


def warm_up(planner, cfg, frame: str = "map") -> dict[str, Any]:
    """Plan, time-parameterise and serialise one short motion on `planner` (see the module doc); what it
    did: {"pair", "ms", "points", "bytes"} or {"skipped": why}. Never raises: it runs on the planner node's
    worker, which an exception would end before the first command."""
    from mapg_robot.motion.narrow import drive_settings
    from mapg_robot.motion.trajectory import time_parameterize
    from mapg_robot.nodes.trajectory_cdr import trajectory_cdr

    t0 = time.perf_counter()
    pair = warm_pair(planner)
    if pair is None:
        return {"skipped": "no two free cells of one region to plan between"}
    try:
        plan = planner.plan(pair[0], [pair[1]])
        drive = drive_settings(plan.narrow, cfg.robot.base, cfg.planner, cfg.trajectory)
        traj = time_parameterize(plan.path_xyyaw, drive.base, drive.trajectory, costmap=planner.costmap,
                                 min_clearance_m=drive.min_clearance_m)
        size = sum(map(len, trajectory_cdr(traj, cfg.trajectory.sample_hz, time.time_ns(), frame)))
    except MapgError as exc:  # PlanningError, TrajectoryError: the warm-up only warms
        log.debug("planner warm-up on the first costmap failed: %s", exc)
        return {"skipped": str(exc), "pair": pair}
    except Exception as exc:  # anything else (OMPL, ruckig, numpy) would kill the worker before any command
        log.warning("planner warm-up on the first costmap failed unexpectedly", exc_info=True)
        return {"skipped": f"{type(exc).__name__}: {exc}", "pair": pair}
    return {"pair": pair, "ms": round(1e3 * (time.perf_counter() - t0), 1), "points": int(len(plan.path_xyyaw)),
            "bytes": size}
