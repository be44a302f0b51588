"""Rooms segmented from a floor grid, kept on disk by the grid's digest (a cold `mapg ground` on a
Hydra graph without rooms).

`mapping.rooms.segment_rooms` imports scipy.ndimage and skimage (≈ 0.35 s on 2 cores) and runs a
distance transform, a watershed and the merging (≈ 0.05 s): more than half of a cold command's
CPU for the same answer every time the same map is opened. `segmented(grid, resolution, origin)`
returns its rooms from `cache_dir()/rooms/rooms-<key>.json` when that file is for this key, else
segments and writes the file (atomically; a cache that cannot be written is only not kept). The
key is a SHA-256 over the cache version, the grid (shape, dtype, bytes), its cell size and origin,
the source of the segmentation code and its default configuration, and the numpy, scipy and
scikit-image versions: a changed map, segmentation or library gives another key, so a stale file
is never read. Polygons are stored as JSON floats (repr: read back bit for bit).
"""

from __future__ import annotations

import hashlib
import json
import os
from importlib import metadata
from pathlib import Path

import numpy as np

from mapg_robot.grounding.wordnet_cache import cache_dir
from mapg_robot.scenegraph.model import RoomNode

#: Bump when what a cache file holds, or how it is read, changes.
CACHE_VERSION = 1
SCHEMA = "mapg-rooms-cache"
_PKG = Path(__file__).resolve().parent.parent
#: The files whose code (or defaults) decide the segmentation.
SOURCES = ("mapping/rooms.py", "mapping/polygon.py", "mapping/room_filter.py", "config/mapping_maps.py")
LIBRARIES = ("numpy", "scipy", "scikit-image")


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "-"


def rooms_key(grid: np.ndarray, resolution: float, origin: tuple[float, float]) -> str:
    """Hex key of a segmentation input (see the module docstring)."""
    g = np.ascontiguousarray(grid)
    h = hashlib.sha256(f"{SCHEMA}-v{CACHE_VERSION}|{g.shape}|{g.dtype.str}|{float(resolution)!r}|"
                       f"{float(origin[0])!r},{float(origin[1])!r}".encode())
    h.update(g.tobytes())
    for rel in SOURCES:
        h.update(f"|{rel}:".encode())
        h.update((_PKG / rel).read_bytes())
    h.update("|".join(f"{d}={_version(d)}" for d in LIBRARIES).encode())
    return h.hexdigest()[:32]


def rooms_path(key: str, directory: Path | None = None) -> Path:
    return (directory or cache_dir()) / "rooms" / f"rooms-{key}.json"


def _read(path: Path, key: str) -> list[RoomNode] | None:
    try:
        doc = json.loads(path.read_text())
        if doc.get("schema") != SCHEMA or doc.get("version") != CACHE_VERSION or doc.get("key") != key:
            return None
        return [RoomNode(str(r["id"]), "room", np.array(r["polygon"], dtype=float)) for r in doc["rooms"]]
    except (OSError, ValueError, KeyError, TypeError):  # absent or damaged: segment again
        return None


def _write(path: Path, key: str, rooms: list[RoomNode]) -> None:
    doc = {"schema": SCHEMA, "version": CACHE_VERSION, "key": key,
           "rooms": [{"id": r.id, "polygon": np.asarray(r.polygon, float).tolist()} for r in rooms]}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(doc))
        os.replace(tmp, path)
    except OSError:  # a read-only or full disk: the rooms are only not kept
        try:
            tmp.unlink()
        except OSError:
            pass


def segmented(grid: np.ndarray, resolution: float, origin: tuple[float, float],
              directory: Path | None = None) -> list[RoomNode]:
    """`mapping.rooms.segment_rooms(grid, resolution, origin)`, from the cache when it holds them."""
    key = rooms_key(grid, resolution, origin)
    path = rooms_path(key, directory)
    rooms = _read(path, key)
    if rooms is None:
        from mapg_robot.mapping.rooms import segment_rooms  # scipy.ndimage, skimage: only on a miss

        rooms = segment_rooms(grid, resolution, origin)
        _write(path, key, rooms)
    return rooms
