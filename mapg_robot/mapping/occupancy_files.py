"""Nav2 map_server files of an occupancy grid: NAME.pgm + NAME.yaml (`save_map`, `load_map`).

Files follow Nav2 map_server (trinary): PGM 254 free, 0 occupied, 205 unknown, first image
row = highest y; the YAML writes free_thresh 0.196 so map_server reads 205 back as unknown
(Nav2 computes occ = 1 - 205/255 = 0.196, which its default free_thresh 0.25 would call free).
Writes are atomic: temp file in the target directory, fsync, os.replace.
Import these from mapping/occupancy.py, as callers do.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np
import yaml

from mapg_robot.mapping.grid_view import GridView, OccupancyError

PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN = 254, 0, 205
NAV2_FREE_THRESH, NAV2_OCCUPIED_THRESH = 0.196, 0.65


def _atomic_write(path: Path, data: bytes) -> None:
    if not path.parent.is_dir():
        raise OccupancyError(f"cannot write {path}: directory {path.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise OccupancyError(f"cannot write {path}: {e.strerror or e}") from e
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise OccupancyError(f"cannot write {path}: {e.strerror or e}") from e
        raise
    with contextlib.suppress(OSError):
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def save_map(view: GridView, path: str | Path) -> tuple[Path, Path]:
    """Write NAME.pgm then NAME.yaml (Nav2 trinary), each atomically; returns (pgm, yaml)."""
    p = Path(path)
    stem = p.with_suffix("") if p.suffix in (".yaml", ".yml", ".pgm") else p
    pgm, yml = stem.with_name(stem.name + ".pgm"), stem.with_name(stem.name + ".yaml")
    g = np.asarray(view.grid)
    img = np.full(g.shape, PGM_UNKNOWN, dtype=np.uint8)
    img[(g >= 0) & (g <= round(NAV2_FREE_THRESH * 100))] = PGM_FREE
    img[(g >= round(NAV2_OCCUPIED_THRESH * 100)) & (g <= 100)] = PGM_OCCUPIED
    head = f"P5\n# mapg-robot occupancy\n{g.shape[1]} {g.shape[0]}\n255\n".encode()
    _atomic_write(pgm, head + img[::-1].tobytes())
    meta = {"image": pgm.name, "mode": "trinary", "resolution": float(view.resolution),
            "origin": [float(view.origin_xy[0]), float(view.origin_xy[1]), 0.0], "negate": 0,
            "occupied_thresh": NAV2_OCCUPIED_THRESH, "free_thresh": NAV2_FREE_THRESH}
    _atomic_write(yml, yaml.safe_dump(meta, sort_keys=False, default_flow_style=None).encode())
    return pgm, yml


def _read_pgm(path: Path) -> np.ndarray:
    """(H, W) uint8 image of a binary (P5) or ASCII (P2) PGM, first row = top of the image."""
    from mapg_robot.pgm import PgmError, read_pgm

    try:
        return read_pgm(path.read_bytes(), f"map image {path}")
    except OSError as e:
        raise OccupancyError(f"cannot read map image {path}: {e.strerror or e}") from None
    except PgmError as e:
        raise OccupancyError(str(e)) from None


def load_map(yaml_path: str | Path) -> GridView:
    """Read a Nav2 map_server YAML + image (trinary or scale mode, negate) into ROS grid values."""
    yp = Path(yaml_path)
    try:
        meta = yaml.safe_load(yp.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise OccupancyError(f"cannot read map file {yp}: {getattr(e, 'strerror', None) or e}") from None
    if not isinstance(meta, dict) or not {"image", "resolution", "origin"} <= set(meta):
        raise OccupancyError(f"map file {yp} is not a map_server YAML (it needs image, resolution and origin)")
    try:
        res, origin = float(meta["resolution"]), (float(meta["origin"][0]), float(meta["origin"][1]))
        occ_t, free_t = float(meta.get("occupied_thresh", 0.65)), float(meta.get("free_thresh", 0.25))
        negate = int(meta.get("negate", 0))
    except (TypeError, ValueError, IndexError, KeyError):
        raise OccupancyError(f"map file {yp} has a malformed resolution, origin, threshold or negate value") from None
    img = _read_pgm((yp.parent / str(meta["image"])))
    shade = img.astype(np.float64) / 255.0
    occ = shade if negate else 1.0 - shade
    g = np.full(img.shape, -1, dtype=np.int8)
    if str(meta.get("mode", "trinary")) == "scale":
        mid = (occ >= free_t) & (occ <= occ_t)
        g[mid] = np.rint((occ[mid] - free_t) / (occ_t - free_t) * 100.0).astype(np.int8)
    g[occ > occ_t] = 100
    g[occ < free_t] = 0
    return GridView(g[::-1].copy(), res, origin)
