"""Load whatever `mapg ground --map PATH` names, detected by content, with its free space.

Accepted (`MapSource.kind`):
- "map_folder": a folder written by `mapg map` (scene_graph.json + map.yaml / map.pgm, Nav2);
  a path to its map.yaml or scene_graph.json works too;
- "scene_graph": our versioned JSON (schema "mapg-scene-graph/1");
- "sim_gt": the simulator's ground-truth sidecar (schema "mapg-sim-gt/1", design.md section 6);
- "hydra": a Hydra / spark_dsg JSON export (SPARK_DSG_header or nodes + edges).
Anything else raises SourceError with one sentence saying what was found and what is accepted.

Free space: the folder's map.yaml, else the graph's occupancy reference; with rooms, cells farther
than `rooms_margin_m` from every room are dropped (a simulator's PGM marks the outside of the
building free). Without occupancy (Hydra): the free space the graph itself holds
(grounding/graph_freespace.py: its 2D places' boundaries, a `mesh.ply` next to it, else the hull of
its places), else within `open_margin_m` of a room or an object, outside object footprints —
there is no wall information, so it errs towards open.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.config.grounding import GroundingConfig, MapSourceConfig
from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.errors import MapgError
from mapg_robot.gridops import distance_to_nearest
from mapg_robot.grounding.freespace import FreeSpace, FreeSpaceError
from mapg_robot.grounding.graph_freespace import graph_freespace
from mapg_robot.grounding.graph_freespace import rasterize as _rasterize
from mapg_robot.grounding.infer_front import infer_fronts
from mapg_robot.grounding.kernels import AnchorGeom
from mapg_robot.scenegraph.model import SceneGraph, SceneGraphError

ACCEPTED = ("a map folder from 'mapg map', a mapg scene-graph JSON, a Hydra / spark_dsg JSON "
            "or a simulator ground-truth JSON")


class SourceError(MapgError):
    """A --map path that is missing, unreadable or not a scene-graph source."""


@dataclass
class MapSource:
    graph: SceneGraph
    freespace: FreeSpace | None
    kind: str
    path: Path
    notes: list[str] = field(default_factory=list)
    load_ms: float = 0.0

    def to_json(self) -> dict[str, Any]:
        fs = self.freespace
        return {"path": str(self.path), "kind": self.kind, "objects": len(self.graph.objects),
                "rooms": len(self.graph.rooms), "notes": list(self.notes), "load_ms": round(self.load_ms, 3),
                "freespace": None if fs is None else {"source": fs.source, "shape": list(fs.shape),
                                                      "resolution": fs.resolution,
                                                      "bounds": [round(v, 4) for v in fs.bounds],
                                                      "free_cells": int(fs.free.sum())}}


def _read_doc(path: Path) -> Any:
    from mapg_robot.scenegraph.io import parse_json

    try:
        raw = path.read_bytes()
    except OSError as e:
        raise SourceError(f"cannot read the map {path}: {e.strerror or e}") from None
    head = raw[:64].lstrip()
    if not head.startswith((b"{", b"[")):
        raise SourceError(f"{path} is not a map: expected {ACCEPTED}")
    try:
        return parse_json(raw.decode("utf-8"), "it")
    except UnicodeDecodeError:
        raise SourceError(f"{path} is not a map: expected {ACCEPTED}") from None
    except SceneGraphError as e:
        raise SourceError(f"{path} is not a map ({e})") from None


def detect_kind(doc: Any) -> str | None:
    """"scene_graph" | "sim_gt" | "hydra" for a parsed JSON document, None when it is none of them."""
    if not isinstance(doc, dict):
        return None
    schema = doc.get("schema")
    if isinstance(schema, str):
        name = schema.partition("/")[0]
        return {"mapg-scene-graph": "scene_graph", "mapg-sim-gt": "sim_gt"}.get(name)
    if "SPARK_DSG_header" in doc or (isinstance(doc.get("nodes"), list) and "edges" in doc):
        return "hydra"
    return None


def _hydra(path: Path, doc: Any, cfg: MapSourceConfig, notes: list[str]) -> SceneGraph:
    from mapg_robot.scenegraph.hydra import from_hydra, guess_up_axis

    up = cfg.hydra_up_axis
    if up == "auto":
        try:
            up = guess_up_axis(doc)
        except SceneGraphError:
            up = "z"
            notes.append("Hydra up axis could not be guessed; z-up assumed")
    notes.append(f"Hydra graph read as {up}-up")
    graph = from_hydra(doc, up_axis=up)
    graph.metadata["source_path"] = str(path)
    return graph


def _graph_from_file(path: Path, cfg: MapSourceConfig, notes: list[str]) -> tuple[SceneGraph, str]:
    from mapg_robot.scenegraph.groundtruth import from_groundtruth
    from mapg_robot.scenegraph.io import from_dict

    doc = _read_doc(path)
    kind = detect_kind(doc)
    if kind is None:
        what = f"a {doc['schema']} file" if isinstance(doc, dict) and isinstance(doc.get("schema"), str) else \
            "a JSON file of another kind"
        raise SourceError(f"{path} is {what}, not a map: expected {ACCEPTED}")
    try:
        if kind == "scene_graph":
            graph = from_dict(doc, str(path))
            graph.metadata.setdefault("source_path", str(path))
        elif kind == "sim_gt":
            graph = from_groundtruth(doc)
            graph.metadata["source_path"] = str(path)
        else:
            graph = _hydra(path, doc, cfg, notes)
    except SceneGraphError as e:
        raise SourceError(str(e)) from None
    return graph, kind


def _map_folder(path: Path) -> Path:
    from mapg_robot.mapping.map_store import open_map_dir

    try:
        return open_map_dir(path)
    except MapgError:
        if (path / "scene_graph.json").is_file():
            return path  # a partial folder (no trajectory / summary): the graph and map are enough
        if not path.is_dir():
            raise SourceError(f"the map {path} does not exist") from None
        raise SourceError(f"{path} is a folder without scene_graph.json: expected {ACCEPTED}") from None


def _restrict_to_rooms(fs: FreeSpace, graph: SceneGraph, margin: float) -> tuple[FreeSpace, int]:
    """Free/known cells only inside (or within `margin` of) a room polygon; (new free space, cells dropped)."""
    res = fs.resolution
    inside = _rasterize([r.polygon for r in graph.rooms.values()], fs.origin, res, fs.shape)
    if margin > 0:
        inside |= distance_to_nearest(inside) * res <= margin + 1e-9
    dropped = int((fs.free & ~inside).sum())
    if dropped == 0:
        return fs, 0
    # object footprints stay known (the air above a bathtub against a wall is still free at its height)
    known = fs.known & (inside | fs.footprints())
    passable = None if fs.passable is None else fs.passable & inside
    return dataclasses.replace(fs, free=fs.free & inside, known=known, passable=passable, _cache={}), dropped


def open_freespace(graph: SceneGraph, cfg: MapSourceConfig, spatial: SpatialConfig) -> FreeSpace:
    """Without occupancy: open space near rooms and objects, object footprints blocked (see module doc)."""
    objs = [AnchorGeom.from_object(o, spatial.front_confidence_min) for o in graph.objects.values()]
    polys = [r.polygon for r in graph.rooms.values()] + [a.polygon for a in objs]
    if not polys:
        raise SourceError("the map has no rooms and no objects to derive free space from")
    res, m = spatial.resolution, cfg.open_margin_m
    pts = np.vstack(polys)
    lo = np.floor((pts.min(axis=0) - m - res) / res) * res
    hi = pts.max(axis=0) + m + res
    shape = (int(np.ceil((hi[1] - lo[1]) / res)), int(np.ceil((hi[0] - lo[0]) / res)))
    seed = _rasterize(polys, (float(lo[0]), float(lo[1])), res, shape)
    known = distance_to_nearest(seed) * res <= m
    fs = FreeSpace.from_masks((float(lo[0]), float(lo[1])), res, np.zeros(shape, bool), known, objs,
                              floor_z=graph.floor_z, block_height_m=spatial.block_height_m,
                              source=f"open space within {m:g} m of rooms and objects (no occupancy)", sensed=False)
    return fs


def _freespace(graph: SceneGraph, kind: str, base: Path, cfg: MapSourceConfig, spatial: SpatialConfig,
               notes: list[str]) -> FreeSpace:
    objs = [AnchorGeom.from_object(o, spatial.front_confidence_min) for o in graph.objects.values()]
    fs: FreeSpace | None = None
    try:
        if kind == "map_folder" and (base / "map.yaml").is_file():
            from mapg_robot.mapping.occupancy_files import load_map  # not mapping.occupancy: its ray casting,
            # depth layer and pydantic OccupancyConfig are ≈ 35 ms of a cold `mapg ground` on a map folder

            view = load_map(base / "map.yaml")
            fs = FreeSpace.from_occupancy(view.grid, view.resolution, view.origin_xy, objs, floor_z=graph.floor_z,
                                          block_height_m=spatial.block_height_m)
            fs.source = str(base / "map.yaml")
        elif graph.occupancy is not None:
            occ = graph.occupancy
            pgm = Path(occ.pgm) if Path(occ.pgm).is_absolute() else base / occ.pgm
            if pgm.is_file():
                fs = FreeSpace.from_pgm(pgm, occ.resolution, occ.origin_xy, objs, floor_z=graph.floor_z,
                                        block_height_m=spatial.block_height_m)
            else:
                notes.append(f"occupancy image {pgm} not found; free space derived from rooms and objects")
    except (FreeSpaceError, MapgError) as e:
        raise SourceError(f"the occupancy map of {base} cannot be used: {e}") from None
    if fs is None:  # no grid: the free space the graph holds (places, a mesh next to it), else open space
        fs = graph_freespace(graph, base, spatial.resolution, spatial.block_height_m, spatial.front_confidence_min,
                             notes)
        return fs if fs is not None else open_freespace(graph, cfg, spatial)
    if cfg.rooms_margin_m is not None and graph.rooms:
        fs, dropped = _restrict_to_rooms(fs, graph, cfg.rooms_margin_m)
        if dropped:
            notes.append(f"{dropped} free cells farther than {cfg.rooms_margin_m:g} m from every room dropped")
    return fs


def load_source(path: str | Path, config: GroundingConfig | None = None) -> MapSource:
    """The scene graph and free space of a --map PATH (see the module docstring); SourceError otherwise."""
    t0 = time.perf_counter()
    cfg = config or GroundingConfig()
    p = Path(path)
    notes: list[str] = []
    if p.is_file() and p.suffix.lower() in (".yaml", ".yml", ".pgm") and (p.parent / "scene_graph.json").is_file():
        p = p.parent  # map.yaml / map.pgm of a map folder
    if p.is_file() and p.name == "scene_graph.json" and (p.parent / "map.yaml").is_file():
        p = p.parent
    if p.is_dir() or (not p.exists() and p.parent.is_dir() and any(p.parent.glob(f".{p.name}.old-*"))):
        folder = _map_folder(p)
        graph, inner = _graph_from_file(folder / "scene_graph.json", cfg.map_source, notes)
        kind, base = "map_folder", folder
        if inner != "scene_graph":
            notes.append(f"scene_graph.json of the folder is a {inner} file")
    elif p.is_file():
        graph, kind = _graph_from_file(p, cfg.map_source, notes)
        base = p.parent
    else:
        raise SourceError(f"the map {p} does not exist")
    if not graph.objects and not graph.rooms:
        raise SourceError(f"the map {p} has no objects and no rooms to ground commands in")
    fs = _freespace(graph, kind, base, cfg.map_source, cfg.spatial, notes)
    if kind == "hydra" and not any(o.has_front for o in graph.objects.values()):
        n = infer_fronts(graph, fs)  # axis-aligned boxes: fronts from what each one backs onto
        notes.append(f"fronts inferred for {n} of {len(graph.objects)} boxes from the walls behind them")
    if kind == "hydra" and not graph.rooms and fs is not None:
        from mapg_robot.grounding.graph_rooms import rooms_from_places

        rooms = rooms_from_places(graph, fs)  # no room layer: rooms from the places' floor, named by contents
        if rooms:
            notes.append(f"{len(rooms)} rooms segmented from the places' free space and named by their objects: "
                         + ", ".join(sorted(rooms.values())))
    return MapSource(graph, fs, kind, p, notes, 1e3 * (time.perf_counter() - t0))


def describe(src: MapSource) -> str:
    """One line: what was loaded."""
    return (f"{src.kind.replace('_', ' ')} {src.path}: {len(src.graph.objects)} objects, "
            f"{len(src.graph.rooms)} rooms" + (f"; {src.notes[0]}" if src.notes else ""))


__all__ = ["ACCEPTED", "MapSource", "SourceError", "describe", "detect_kind", "load_source", "open_freespace"]
