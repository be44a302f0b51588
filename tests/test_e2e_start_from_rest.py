"""Start from rest (issue 14 item 3): a live run whose robot has not moved yet can be commanded.

The simulator (seed 7) and the mapping, grounding, planner and control nodes start; nobody
drives. The robot stands on cells its own body hides from the lidars, and only its first scans
and camera frames exist. A command to an object it sees from there must ground (no "should I
get as close as I can?") and plan: its footprint and the space the first scans show free are free.
"""

from __future__ import annotations

import math

from mapg_robot.bench.closed_loop import ClosedLoop
from tests.conftest import wait_for


def test_a_robot_that_never_moved_grounds_and_plans_toward_seen_space(tmp_path):
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import MapgError

    cfg = load_config(None, environ={})
    cfg = cfg.model_copy(update={"control": cfg.control.model_copy(update={"stale_after_s": 0.6}),
                                 "control_node": cfg.control_node.model_copy(update={"deadline_s": 0.3})})
    with ClosedLoop(cfg, seed=7, gt_dir=tmp_path, domain_id=63, sim_process=False, control_process=False) as loop:
        start = loop.sim.status()["pose"]

        def unique_object():
            try:
                doc = loop.bus.query_json(loop.cfg.mapping_node.graph_key, timeout_s=2.0)
            except MapgError:
                return None
            objs = doc.get("objects") or []
            labels = [o["label"] for o in objs]
            near = sorted((math.hypot(o["center"][0] - start[0], o["center"][1] - start[1]), o["label"])
                          for o in objs if labels.count(o["label"]) == 1)  # the nearest: the first scans saw it best
            return near[0][1] if near else None

        label = wait_for(unique_object, 60.0, "no object in the live map")

        def grounded_command():  # the grounding node's copy of the graph follows the mapping node's deltas
            res = loop.command(f"go to the {label}", timeout_s=30.0)
            return None if res.get("clarification_kind") == "absent_anchor" else res

        res = wait_for(grounded_command, 60.0, f"the grounding node never learned the {label}", step_s=0.5)
        assert res["status"] == "grounded" and res["will_move"], (res["message"], res.get("clarification"))
        plan = wait_for(lambda: next((p for p in list(loop._plans) if p.get("command_id") == res["command_id"]), None),
                     30.0, "no plan result")
        # planned; or, when the only way there runs through space the first scans have not seen, refused
        # with the reason per candidate goal (never a bare refusal)
        assert plan["status"] in ("planned", "fallback") or "candidate 0:" in plan["message"], plan["message"]
        assert res["robot_pose"] is not None and abs(res["robot_pose"][0] - start[0]) < 0.1
        loop.command("stop")
