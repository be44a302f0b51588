"""PoseGraph2D persistence: one .npz (`FORMAT`), written atomically, rebuilt into a fresh iSAM2.

`PoseGraph2D.save` / `PoseGraph2D.load` delegate here. The file holds `meta` (JSON as uint8: the
format, the config, the path length, the path at the last closure and every LoopClosure), the
keyframes (`kf_*`: id, stamp, T_map_base, T_odom_base, T_odom_base_wheel (NaN = none), path_m;
their points concatenated, split by `points_offsets`) and the factors (`f_*`: kind, (i, j),
xy_yaw, sigmas, robust, cov (NaN = diagonal only; absent in older files)).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from mapg_robot.config.pose_graph import PoseGraphConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.loop_closure import LoopCloser
from mapg_robot.mapping.pose_graph import Factor, Keyframe, PoseGraph2D
from mapg_robot.mapping.types import LoopClosure

FORMAT = "mapg-pose-graph-2d/1"


def save(graph: PoseGraph2D, path: str | Path, optimize: bool = True) -> Path:
    """Write `graph`'s keyframes, factors and closures to one .npz atomically (temp + fsync + rename),
    after converging the estimate (`optimize`) unless told not to."""
    if optimize:
        graph.optimize()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = [k.points_base.reshape(-1, 3) for k in graph.keyframes]
    nan4 = np.full((4, 4), np.nan)
    meta = {"format": FORMAT, "config": graph.config.model_dump(mode="json"), "path_now": graph._path_now,
            "last_closure_path": graph._last_closure_path,
            "loop_closures": [{"i": lc.i, "j": lc.j, "T_i_j": np.asarray(lc.T_i_j).tolist(), "fitness": lc.fitness,
                               "rmse": lc.rmse if math.isfinite(lc.rmse) else None, "accepted": lc.accepted,
                               "reason": lc.reason} for lc in graph.loop_closures]}
    arrays = {
        "meta": np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
        "kf_id": np.array([k.id for k in graph.keyframes], dtype=np.int64),
        "kf_stamp_ns": np.array([k.stamp_ns for k in graph.keyframes], dtype=np.int64),
        "kf_T_map_base": np.array([k.T_map_base for k in graph.keyframes]).reshape(-1, 4, 4),
        "kf_T_odom_base": np.array([k.T_odom_base for k in graph.keyframes]).reshape(-1, 4, 4),
        "kf_T_odom_base_wheel": np.array([k.T_odom_base_wheel if k.T_odom_base_wheel is not None else nan4
                                          for k in graph.keyframes]).reshape(-1, 4, 4),
        "kf_path_m": np.array(graph.path_m, dtype=float),
        "points": np.concatenate(pts).astype(np.float32) if pts else np.zeros((0, 3), np.float32),
        "points_offsets": np.cumsum([0] + [len(p) for p in pts]).astype(np.int64),
        "f_kind": np.array([f.kind for f in graph.factors], dtype="U8"),
        "f_ij": np.array([[f.i, f.j] for f in graph.factors], dtype=np.int64).reshape(-1, 2),
        "f_xy_yaw": np.array([f.xy_yaw for f in graph.factors]).reshape(-1, 3),
        "f_sigmas": np.array([f.sigmas for f in graph.factors]).reshape(-1, 3),
        "f_robust": np.array([f.robust for f in graph.factors], dtype=bool),
        "f_cov": np.array([f.cov if f.cov is not None else np.full((3, 3), np.nan) for f in graph.factors]).reshape(-1, 3, 3),
    }
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
    return path


def load(path: str | Path, config: PoseGraphConfig | None = None, loop_closer: LoopCloser | None = None,
         cls: type[PoseGraph2D] = PoseGraph2D) -> PoseGraph2D:
    """Rebuild a saved graph as a `cls` (factors re-added to a fresh iSAM2, saved estimates as initial values)."""
    path = Path(path)
    if not path.is_file():
        raise MapgError(f"pose graph {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as npz:
            z = {k: npz[k] for k in npz.files}
        meta = json.loads(bytes(z["meta"]).decode())
    except Exception as exc:  # not a zip, truncated, no meta: one sentence, no traceback
        raise MapgError(f"pose graph {path} is not a readable .npz pose graph ({exc.__class__.__name__})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise MapgError(f"pose graph {path} has format '{got}', this version reads '{FORMAT}'")
    try:
        return _from_arrays(cls, z, meta, config, loop_closer)
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise MapgError(f"pose graph {path} is incomplete or inconsistent ({exc.__class__.__name__}: {exc})") from None


def _from_arrays(cls: type[PoseGraph2D], z: dict, meta: dict, config: PoseGraphConfig | None,
                loop_closer: LoopCloser | None) -> PoseGraph2D:
    if config is None:
        config = PoseGraphConfig.model_validate(meta["config"])
    g = cls(config, loop_closer)
    off = z["points_offsets"]
    for n, kid in enumerate(z["kf_id"]):
        W = z["kf_T_odom_base_wheel"][n]
        pts = z["points"][off[n]:off[n + 1]].astype(np.float64)
        g.keyframes.append(Keyframe(int(kid), int(z["kf_stamp_ns"][n]), z["kf_T_map_base"][n].copy(),
                                    z["kf_T_odom_base"][n].copy(), pts, None if np.isnan(W).any() else W.copy(),
                                    loop_closer.descriptor(pts) if loop_closer is not None else None))
    g.path_m = [float(x) for x in z["kf_path_m"]]
    g._path_now = float(meta.get("path_now", g.path_m[-1] if g.path_m else 0.0))
    g._last_closure_path = meta.get("last_closure_path")
    values = g._current_values()
    covs = z["f_cov"] if "f_cov" in z else np.full((len(z["f_kind"]), 3, 3), np.nan)  # older files: diagonal only
    factors = [Factor(str(kind), int(ij[0]), int(ij[1]), xy.copy(), s.copy(), bool(r),
                      None if np.isnan(cv).any() else cv.copy())
               for kind, ij, xy, s, r, cv in zip(z["f_kind"], z["f_ij"], z["f_xy_yaw"], z["f_sigmas"], z["f_robust"], covs)]
    g._add_factors(factors, values)
    g._refresh()
    g.loop_closures = [LoopClosure(d["i"], d["j"], np.array(d["T_i_j"]), d["fitness"],
                                   d["rmse"] if d["rmse"] is not None else float("inf"), d["accepted"], d["reason"])
                       for d in meta["loop_closures"]]
    return g
