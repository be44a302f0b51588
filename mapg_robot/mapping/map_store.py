"""A map folder written as one unit: staged, fsynced, then swapped in by rename.

`maps/NAME/` holds trajectory.tum, pose_graph.npz, map.pgm + map.yaml, scene_graph.json,
config.resolved.yaml, map.png and summary.json, and depth_obstacles.npz when the depth camera's
obstacle layer saw anything (per keyframe: the camera origin and points in its frame, so a
resumed map keeps what only the camera sees). A new version is written to
`maps/.NAME.partial-<pid>/` and swapped in with two renames; a process killed between
them leaves `maps/.NAME.old-<pid>/`, which `open_map_dir` puts back. So killing
`mapg map` at any moment leaves either the old map or the new one, never a mix. What dead
writers left behind is removed by `clean_stale`, when the next `mapg map` to the same place
starts (and when a map is opened); a running writer's folders are left alone.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mapg_robot.errors import MapgError

MAP_FORMAT = "mapg-map/1"
REQUIRED_FILES = ("summary.json", "scene_graph.json", "trajectory.tum", "pose_graph.npz", "map.yaml", "map.pgm")
DEPTH_FILE = "depth_obstacles.npz"
DepthScans = dict[int, list[tuple[np.ndarray, np.ndarray]]]  # keyframe -> [(origin (3,), points (N, 3))] in its frame


def save_depth_scans(path: str | Path, scans: DepthScans) -> None:
    """The depth obstacle layer's inputs (`OccupancyGridMap.depth_scans()`) as one .npz."""
    rows = [(k, o, p) for k, lst in sorted(scans.items()) for o, p in lst]
    np.savez_compressed(path, kf_id=np.array([k for k, _, _ in rows], np.int64).reshape(-1),
                        origin=np.array([o for _, o, _ in rows], float).reshape(-1, 3),
                        offsets=np.cumsum([0] + [len(p) for _, _, p in rows]).astype(np.int64),
                        points=(np.concatenate([p for _, _, p in rows]) if rows else np.zeros((0, 3))).astype(np.float32))


def load_depth_scans(map_dir: str | Path) -> DepthScans:
    """What `save_depth_scans` wrote in a map folder ({} when the folder has none)."""
    path = Path(map_dir) / DEPTH_FILE
    if not path.is_file():
        return {}
    try:
        with np.load(path, allow_pickle=False) as z:
            kf, origin, off, pts = z["kf_id"], z["origin"], z["offsets"], z["points"].astype(float)
        out: DepthScans = {}
        for i, k in enumerate(kf):
            out.setdefault(int(k), []).append((origin[i].copy(), pts[off[i]:off[i + 1]]))
        return out
    except Exception as exc:  # truncated, not a zip, keys missing: one sentence
        raise MapgError(f"{path} is not a readable depth obstacle file ({exc.__class__.__name__}); delete it to "
                        "resume without the camera's obstacles") from None


def _fsync_tree(root: Path) -> None:
    for p in sorted(root.rglob("*")):
        if p.is_file():
            with open(p, "rb") as fh:
                os.fsync(fh.fileno())
    fd = os.open(root, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def clean_stale(out: str | Path) -> list[Path]:
    """Remove what killed writers of `out` left: `.NAME.partial-<pid>/` of processes no longer running,
    and their `.NAME.old-<pid>/` once `out` itself exists again (else open_map_dir puts it back).
    A running writer's folders are never touched. Returns the folders removed."""
    out = Path(out)
    removed = []
    if not out.parent.is_dir():
        return removed
    kinds = ("partial", "old") if out.is_dir() else ("partial",)
    for kind in kinds:
        for stale in out.parent.glob(f".{out.name}.{kind}-*"):
            if stale.is_dir() and not _alive(stale.name.rsplit("-", 1)[-1]):
                shutil.rmtree(stale, ignore_errors=True)
                removed.append(stale)
    return removed


def write_map_dir(out: str | Path, write_files: Callable[[Path], None]) -> Path:
    """Call `write_files(staging_dir)` and swap the result in as `out` atomically."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(out)
    staging = out.parent / f".{out.name}.partial-{os.getpid()}"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir()
    try:
        write_files(staging)
        missing = [f for f in REQUIRED_FILES if not (staging / f).is_file()]
        if missing:
            raise MapgError(f"internal error: the map writer did not produce {', '.join(missing)}")
        _fsync_tree(staging)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    old = out.parent / f".{out.name}.old-{os.getpid()}"
    if out.exists():
        os.rename(out, old)
    os.rename(staging, out)
    fd = os.open(out.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    if old.exists():
        shutil.rmtree(old, ignore_errors=True)
    return out


def open_map_dir(path: str | Path) -> Path:
    """The map folder at `path`, recovering one left half-swapped by a killed writer."""
    p = Path(path)
    if not p.exists():
        olds = sorted(p.parent.glob(f".{p.name}.old-*"), key=lambda q: q.stat().st_mtime)
        if olds:
            os.rename(olds[-1], p)
    if not p.is_dir():
        raise MapgError(f"map folder {p} does not exist")
    missing = [f for f in REQUIRED_FILES if not (p / f).is_file()]
    if missing:
        raise MapgError(f"{p} is not a mapg map folder (missing {', '.join(missing)})")
    clean_stale(p)
    return p


def load_map_dir(path: str | Path, frontend: str | None = None, pose_graph_config=None, loop_closer=None):
    """(summary dict, PoseGraph2D, SceneGraph) of a map folder to resume, after checking that this
    version can extend it: summary.json "format" == MAP_FORMAT, the pose graph's and the scene
    graph's own format versions, and (if given) the odometry front end it was made with.
    Any mismatch is one MapgError sentence; nothing in the folder is changed."""
    import json

    from mapg_robot.mapping.pose_graph import PoseGraph2D
    from mapg_robot.scenegraph.model import SceneGraph

    p = open_map_dir(path)
    try:
        summary = json.loads((p / "summary.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise MapgError(f"{p}/summary.json is not readable JSON ({exc.__class__.__name__})") from None
    fmt = summary.get("format") if isinstance(summary, dict) else None
    if fmt != MAP_FORMAT:
        raise MapgError(f"{p} is a '{fmt}' map folder and this version reads '{MAP_FORMAT}'; map the logs again "
                        "instead of resuming it")
    made_with = summary.get("frontend")
    if frontend is not None and made_with is not None and made_with != frontend:
        raise MapgError(f"{p} was made with the {made_with} front end; resume it with --frontend {made_with} "
                        f"(this run uses {frontend})")
    graph = PoseGraph2D.load(p / "pose_graph.npz", pose_graph_config, loop_closer)
    scene = SceneGraph.load(p / "scene_graph.json")
    return summary, graph, scene


def _alive(pid_text: str) -> bool:
    """Whether the writer that left a staging folder is still running."""
    try:
        os.kill(int(pid_text), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True
