"""Why a closed-loop query's goal was not reachable in the live map: walls, object boxes or the rooms.

The grounding node's free space (nodes/live_map.freespace_from_grid) is the live occupancy grid, minus
free cells farther than `map_source.rooms_margin_m` from every room; a pose must also stand clear of
every blocking object's box. `reach_report` rebuilds it from the same graph and grid the command was
grounded on, asks whether the ground-truth nav pose is reachable from the robot's live pose and a
valid pose (the planner's clearance, the robot's own surroundings free as grounding takes them), and
when it is not, which of the three removes the block:
- `no_room_limit`: reachable once the rooms' limit is lifted (the live rooms leave out a passage);
- `no_boxes`: reachable without the object boxes, and `blocking`: the boxes each of which alone
  keeps the base from standing there (label, id, centre, size);
- neither: the occupancy grid itself closes it (a doorway mapped narrower than the base needs):
  `grid_clearance_m` is the best clearance along the way (the most a base could have), against
  `required_m`.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def _reachable(fs, start_xy, goal_xy, radius: float, planner_cfg) -> bool:
    from mapg_robot.grounding.reach import with_robot

    fs, _ = with_robot(fs, start_xy, radius, planner_cfg)
    labels, _ = fs.components(radius, planner_cfg)
    rs, cs = fs.cell_of(*start_xy)
    rg, cg = fs.cell_of(*goal_xy)
    if not (fs.in_grid(rs, cs) and fs.in_grid(rg, cg)):
        return False
    stands = fs.clearance()[rg, cg] >= fs.required_clearance(radius, planner_cfg)  # clear of the boxes too
    return bool(stands and labels[rs, cs] > 0 and labels[rs, cs] == labels[rg, cg])


def _bottleneck(fs, start_xy, goal_xy) -> float:
    """The widest clearance (m) any 8-connected way from start to goal keeps: the largest c with
    start and goal in one component of {clearance >= c} (bisection over the clearance values)."""
    from scipy import ndimage

    clear = fs.clearance()
    rs, cs = fs.cell_of(*start_xy)
    rg, cg = fs.cell_of(*goal_xy)
    if not (fs.in_grid(rs, cs) and fs.in_grid(rg, cg)):
        return 0.0
    values = np.unique(clear[clear > 0])
    lo, hi, best = 0, len(values) - 1, 0.0
    while lo <= hi:
        mid = (lo + hi) // 2
        lab, _ = ndimage.label(clear >= values[mid], structure=np.ones((3, 3), bool))
        if lab[rs, cs] > 0 and lab[rs, cs] == lab[rg, cg]:
            best, lo = float(values[mid]), mid + 1
        else:
            hi = mid - 1
    return best


def reach_report(graph_doc: dict[str, Any] | None, live_grid, live_pose, nav_xy, gcfg, planner_cfg) -> dict[str, Any] | None:
    """The record described in the module docstring, or None without a graph, a grid or a pose."""
    if graph_doc is None or live_grid is None or live_pose is None:
        return None
    from mapg_robot.grounding.freespace import FreeSpace
    from mapg_robot.grounding.kernels import AnchorGeom
    from mapg_robot.scenegraph.io import from_dict

    graph = from_dict(graph_doc, "the live scene graph")
    sp, radius = gcfg.spatial, gcfg.spatial.footprint_radius
    objs = [AnchorGeom.from_object(o, sp.front_confidence_min) for o in graph.objects.values()]
    start, goal = (float(live_pose[0]), float(live_pose[1])), (float(nav_xy[0]), float(nav_xy[1]))

    def build(boxes):  # the node's free space without the rooms' limit, with these boxes
        return FreeSpace.from_occupancy(live_grid.grid, live_grid.resolution, live_grid.origin_xy, boxes,
                                        occupied_thresh=planner_cfg.occupied_threshold,
                                        free_thresh=planner_cfg.free_threshold, floor_z=graph.floor_z,
                                        block_height_m=sp.block_height_m)

    from mapg_robot.nodes.live_map import freespace_from_grid

    full = freespace_from_grid(graph, live_grid.grid, live_grid.resolution, live_grid.origin_xy, gcfg,
                               planner_cfg.occupied_threshold, planner_cfg.free_threshold)  # the node's own
    out: dict[str, Any] = {"reachable": _reachable(full, start, goal, radius, planner_cfg),
                           "required_m": round(full.required_clearance(radius, planner_cfg), 3)}
    if out["reachable"]:
        return out
    out["no_room_limit"] = _reachable(build(objs), start, goal, radius, planner_cfg)
    out["no_boxes"] = _reachable(build([]), start, goal, radius, planner_cfg)
    if out["no_boxes"]:
        blocking = []
        for i, a in enumerate(objs):
            if a.kind != "object":
                continue
            if _reachable(build(objs[:i] + objs[i + 1:]), start, goal, radius, planner_cfg):
                o = graph.objects.get(a.id)
                blocking.append({"id": a.id, "label": a.label,
                                 "center": None if o is None else [round(float(v), 3) for v in o.center],
                                 "size": None if o is None else [round(float(v), 3) for v in o.size]})
        out["blocking"] = blocking
    else:
        out["grid_clearance_m"] = round(_bottleneck(build([]), start, goal), 3)
    return out
