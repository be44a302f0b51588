"""The live edge's mapping quality across the shaped link (`mapg bench deploy --edge live --quality`).

    with Deployment(workdir, edge="live", save_map=workdir / "edge_map", ...) as d:
        ...drive...
        q = live_edge_quality(d)   # {"ate_rmse_m", "keyframes", "objects", "precision", "recall", ...}

The edge's mapping node maps from what crossed the link (scans, /odom, TF, the camera compressed and
republished), in a process of its own (`mapg node mapping --save`, bench/deploy_edge.start_live) so that its
keyframes and scene graph are written when it ends. Scored as `mapg bench bandwidth --live` scores its
loopback run (bench/bandwidth_quality.score_keyframes): keyframe ATE (SE(3)-aligned) and object precision /
recall against the simulator's ground truth of this run (its trajectory so far and its objects, asked of the
live simulator on the robot by the base probe).
"""

from __future__ import annotations

import os
import signal
import time
from typing import TYPE_CHECKING, Any

from mapg_robot.errors import MapgError

if TYPE_CHECKING:
    from mapg_robot.bench.deploy import Deployment


def live_edge_quality(d: Deployment, stop_timeout_s: float = 300.0) -> dict[str, Any]:
    """Ask the simulator for its ground truth, end the edge's mapping node (it writes its map folder) and score
    that map; raises MapgError in one sentence when there is nothing to score."""
    from mapg_robot.bench.bandwidth_quality import score_keyframes
    from mapg_robot.eval.trajectory import load_tum
    from mapg_robot.scenegraph.model import SceneGraph

    if getattr(d, "mapping", None) is None or d.save_map is None:
        raise MapgError("the deployment's edge mapping node does not save its map: start it with save_map")
    truth = d.workdir / "truth.gt.json"
    t = time.monotonic()
    d.base.send(f"truth {truth}")
    ev = d.base.wait_for(lambda e: e["ev"] == "truth" and e["t"] > t, 30.0)
    if ev is None or "error" in ev:
        raise MapgError(f"the simulator's ground truth could not be read: {(ev or {}).get('error', 'no answer')}")
    t_stop = time.monotonic()
    try:
        os.killpg(d.mapping.pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        code = d.mapping.wait(stop_timeout_s)
    except Exception:
        raise MapgError(f"the edge's mapping node did not end within {stop_timeout_s:g} s") from None
    keyframes = d.save_map / "keyframes.tum"
    if code != 0 or not keyframes.is_file():
        tail = d.log("mapping").strip().splitlines()[-1:]
        raise MapgError(f"the edge's mapping node ended with exit {code} without its map: {tail}")
    out = score_keyframes(load_tum(keyframes), SceneGraph.load(d.save_map / "scene_graph.json"), truth)
    return {**out, "truth_rows": ev["rows"], "save_s": round(time.monotonic() - t_stop, 1), "map": str(d.save_map)}
