"""Write a finished map as a folder (atomically, see map_store) and read its summary back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.app import dump_config
from mapg_robot.eval.trajectory import write_tum
from mapg_robot.fsutil import atomic_write_text
from mapg_robot.mapping.map_store import DEPTH_FILE, MAP_FORMAT, save_depth_scans, write_map_dir
from mapg_robot.scenegraph.refs import OccupancyRef


def write_map(out: str | Path, mapper, cfg, summary: dict[str, Any]) -> Path:
    """Everything `mapg map` promises, swapped in as one unit:
    trajectory.tum (a pose per scan), keyframes.tum, pose_graph.npz, map.pgm + map.yaml (Nav2), scene_graph.json,
    config.resolved.yaml, map.png, summary.json."""
    from mapg_robot.viz.map_png import render_map_png

    graph = mapper.graph
    view = mapper.occupancy.view()
    kfs = mapper.keyframes
    closures = [lc for lc in mapper.pose_graph.loop_closures if lc.accepted]
    by_id = {k.id: k for k in kfs}
    traj = mapper.trajectory_tum()

    def files(d: Path) -> None:
        write_tum(d / "trajectory.tum", traj)
        write_tum(d / "keyframes.tum", mapper.keyframes_tum())
        mapper.pose_graph.save(d / "pose_graph.npz", optimize=False)  # Mapper.finish optimised it
        mapper.occupancy.save(d / "map")
        if depth := mapper.occupancy.depth_scans():
            save_depth_scans(d / DEPTH_FILE, depth)
        graph.occupancy = OccupancyRef(view.resolution, view.origin_xy, "map.pgm")
        graph.save(d / "scene_graph.json")
        atomic_write_text(d / "config.resolved.yaml", dump_config(cfg))
        pairs = [(by_id[lc.i].T_map_base[:2, 3], by_id[lc.j].T_map_base[:2, 3]) for lc in closures
                 if lc.i in by_id and lc.j in by_id]
        render_map_png(d / "map.png", view.grid, view.resolution, view.origin_xy, graph, traj[:, 1:3], pairs,
                       title=f"{summary.get('source', '')}: {len(graph.objects)} objects, {len(graph.rooms)} rooms, "
                             f"{len(closures)} loop closures")
        atomic_write_text(d / "summary.json", json.dumps({"format": MAP_FORMAT, **summary}, indent=2, default=_json))

    return write_map_dir(out, files)


def _json(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
