"""The mapping quality half of `mapg bench bandwidth` (bench/bandwidth.py): the map made from the edge's inputs.

- `map_quality` (offline, deterministic): the log through `mapg map`'s Mapper (configs/mapping_scan2d.yaml, as
  `mapg bench mapping`), each camera frame through the nodes' own codec and decimation (compressed, then
  decompressed), everything else as recorded.
- `live_mapping_node` + `live_quality` (`--live`): the live mapping node on the edge router during the link run,
  fed by the republisher across the relay (or by the raw topics in raw mode); its map scored when the replay is
  done. It sees what a deployment would: frames that arrive late or not at all, the node's own queue and drops.

Both score with `score`: keyframe ATE (SE(3)-aligned, evo, as `mapg bench mapping`), objects mapped / matched
(precision, recall; `eval.objects`), the share of matched objects whose colour is the ground truth's (the RGB
image gives objects their colour), and the cells only the depth camera marks occupied.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError


def _gt(log: Path) -> Path:
    from mapg_robot.bench.mapping import sidecar

    gt_path = sidecar(Path(log))
    if not gt_path.is_file():
        raise MapgError(f"{log} has no ground-truth sidecar {gt_path}: the mapping quality needs a simulated log")
    return gt_path


def score_keyframes(est: np.ndarray, graph, gt_path: Path) -> dict[str, Any]:
    """Keyframe ATE and objects (module docstring) of keyframes `est` (TUM rows) and their scene `graph` against
    a ground-truth sidecar (its trajectory and objects): what `score` and a saved live map (bench/deploy_quality.py)
    share."""
    from mapg_robot.eval.objects import aligned_object_quality
    from mapg_robot.eval.trajectory import load_tum, trajectory_errors
    from mapg_robot.scenegraph.groundtruth import from_groundtruth

    ref, truth = load_tum(gt_path), json.loads(Path(gt_path).read_text())
    if len(est) < 3:
        raise MapgError(f"only {len(est)} keyframes were mapped: too few to score")
    e = trajectory_errors(est, ref, max_dt_s=0.05)
    gt_objects = from_groundtruth(truth, derive=False).objects
    q = aligned_object_quality(graph.objects.values(), est, gt_objects.values(), ref)
    colours = [(graph.objects[p.mapped_id].attributes.get("color"), gt_objects[p.gt_id].attributes.get("color"))
               for p in q.matches]
    rated = [(a, b) for a, b in colours if b]
    return {"ate_rmse_m": e.ate_rmse_m, "keyframes": len(est), "objects": len(graph.objects),
            "objects_matched": q.n_matched, "objects_gt": q.n_gt, "precision": q.precision, "recall": q.recall,
            "median_center_error_m": q.median_center_error_m,
            "colour_agreement": (sum(a == b for a, b in rated) / len(rated)) if rated else None,
            "colour_rated": len(rated)}


def score(mapper, graph, log: Path) -> dict[str, Any]:
    """The numbers of the module docstring for a finished `mapper` and its scene `graph`."""
    out = score_keyframes(mapper.keyframes_tum(), graph, _gt(log))
    g_all, g_lidar = mapper.occupancy.grid(True), mapper.occupancy.grid(False)
    return {**out, "keyframes": len(mapper.keyframes),
            "depth_obstacle_cells": int(np.sum((g_all == 100) & (g_lidar != 100)))}


def _preset(cfg):
    """The scan2d mapping preset with `cfg`'s compress section (what the edge runs)."""
    from mapg_robot.bench.bandwidth_config import with_compress
    from mapg_robot.bench.mapping import load_preset

    return with_compress(load_preset("scan2d", True), cfg.compress.model_dump())


def map_quality(log: Path, cfg, compressed: bool, duration_s: float | None = None) -> dict[str, Any]:
    """Map `log` (its first `duration_s` seconds) offline with the camera as the edge gets it (module docstring)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.nodes.compress_node import edge_streams, robot_streams

    _gt(log)
    mcfg = _preset(cfg)
    mapper = Mapper(mcfg, load_calibration(mcfg.robot.id))
    pairs = list(zip(robot_streams(cfg), edge_streams(cfg))) if compressed else []  # the same order, stream by stream
    there, back = {r.source: r for r, _ in pairs}, {r.source: e for r, e in pairs}
    seen: dict[str, int] = {}
    kept: dict[str, int] = {}
    codec_ms: dict[str, list[float]] = {}
    t0 = time.perf_counter()
    first = None
    for m in read_messages(log):
        first = m.log_time_ns if first is None else first
        if duration_s is not None and (m.log_time_ns - first) * 1e-9 > duration_s:
            break
        if mapper.ignores(m.topic):
            continue
        msg = deserialize(m.cdr, m.msgtype)
        s = there.get(m.topic)
        if s is not None:
            n = seen[m.topic] = seen.get(m.topic, -1) + 1
            if not s.keeps(n, m.cdr):  # the node's decimation: the same stamps for colour and depth
                continue
            kept[m.topic] = kept.get(m.topic, 0) + 1
            if s.convert is not None:
                c0 = time.perf_counter()
                msg = back[m.topic].convert(s.convert(msg))
                codec_ms.setdefault(m.topic, []).append((time.perf_counter() - c0) * 1e3)
        mapper.feed(m.topic, msg, m.log_time_ns)
    graph = mapper.finish()
    out = {"mode": "compressed" if compressed else "raw", **score(mapper, graph, log), "frames": kept,
           "codec_ms_p50": {t: float(np.median(v)) for t, v in codec_ms.items()}, "wall_s": time.perf_counter() - t0}
    return out


def live_mapping_node(cfg, compressed: bool):
    """A factory for link_run's `edge_node`: the live mapping node with the edge's camera topics."""
    from mapg_robot.bench.bandwidth_config import edge_config
    from mapg_robot.calibration import load_calibration
    from mapg_robot.nodes.mapping_node import MappingNode

    mcfg = _preset(cfg)
    ecfg = edge_config(mcfg) if compressed else mcfg
    calibration = load_calibration(ecfg.robot.id)

    def build(bus_config):
        return MappingNode(ecfg.model_copy(update={"bus": bus_config}), calibration=calibration, auto=False)

    return build


def live_quality(node, log: Path) -> dict[str, Any]:
    """Score a closed live mapping node's map; its counters say what it took and dropped."""
    if node.failure:
        raise MapgError(f"the live mapping node failed: {node.failure}")
    graph = node.mapper.finish()
    st = node.status().values
    return {**score(node.mapper, graph, log), "processed": node.processed, "dropped": st.get("dropped"),
            "lag_s": st.get("lag_s")}
