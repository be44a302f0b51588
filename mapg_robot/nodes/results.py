"""The JSON records the runtime nodes publish (std_msgs/String) and the command queryable answers.

`mapg-grounding-result/1` (grounding node, `/mapg/grounding/result` and the `mapg/command`
reply): the `mapg ground --json` record (query, type, status, clauses, anchor, goal_xyz,
nav_pose, waypoints, frame, selected_objects, clarification, options, warnings; the ledger only
with `grounding_node.result_ledger`) plus
  schema, command_id, stamp_ns (receipt; the goal messages carry it as header stamp), source
  ("topic" | "query"), status ("grounded" | "clarification" | "error" | "stopped" | "declined": a
  question answered "no, never mind"), kind (errors: "no_map", "bad_command", "busy", "bad_answer";
  stops: "stop", "cancel"; "declined"), message (one sentence
  for the operator), will_move, candidates ([x, y, yaw] in planner order), robot_pose,
  graph_version, elapsed_ms, waited_ms (receipt -> grounding began: the queue and the free space's
  refresh; commands the worker grounds), timings_ms;
  clarification_id (a question that can be answered: null otherwise), clarification_subject
  ("clauses[0].anchor", "clauses[1]" for a frame, ...), clarification_expires_ns (wall clock),
  every option (grounding/options.py: kind, option_id, text, says) with its option_id (the node id
  an anchor option names, the frame of a frame option, "closest", "spot", "no"); nav_reason (why
  nav_pose is null when there is a goal); answer_to ({clarification_id, option_id, command_id of
  the question, reason: null or why the answer was refused, reply: the typed words when the answer
  was typed text such as "yes" or "2"}) on the result of an answer.

`mapg-plan-result/1` (planner node, `/mapg/plan/result`):
  schema, command_id, goal_stamp_ns, trajectory_stamp_ns, status ("planned" | "fallback" |
  "failed" | "no_map" | "no_pose" | "cancelled"), message, received_ns (the candidates' receipt, wall
  clock), waited_ms (in the queue and for a costmap rebuild), plan_ms, smooth_ms, total_ms (candidates
  received -> trajectory published), publish_ms (its CDR written and put on the bus), goal_index,
  goal_xyyaw, tried ([{goal, reason}]),
  start_xyyaw, start_velocity (map frame), pose_age_s, length_m, duration_s, points, notes; replan
  (null, or why this plan replaces the one the base was driving: nodes/replan.py); narrow (planned
  through a narrow passage at footprint + planner.narrow_inflation_m, driven slower: motion/narrow.py).
"""

from __future__ import annotations

import math
from typing import Any

GROUNDING_SCHEMA = "mapg-grounding-result/1"
PLAN_SCHEMA = "mapg-plan-result/1"
_EMPTY = {"type": None, "clauses": [], "anchor": None, "goal_xyz": None, "nav_pose": None, "waypoints": [],
          "frame": None, "selected_objects": [], "clarification": None, "clarification_kind": None, "options": [],
          "warnings": []}


def _r(v: Any, nd: int = 4) -> Any:
    return None if v is None else [round(float(x), nd) for x in v]


def grounded_message(result: Any, will_move: bool) -> str:
    """One sentence for the operator about a grounded result."""
    a = result.anchor
    by = f" ({a.label} {a.id})" if a is not None and a.id else ""
    if result.selected_objects:
        names = ", ".join(f"{o.label} {o.id}" for o in result.selected_objects)
        head = f"answer: {names}"
    elif result.goal_xyz is not None:
        head = f"the goal is at x={result.goal_xyz[0]:.2f}, y={result.goal_xyz[1]:.2f}{by}"
    else:
        head = f"grounded{by}"
    n = result.nav_pose
    if will_move and n is not None:
        return f"going to x={n[0]:.2f}, y={n[1]:.2f} facing {math.degrees(n[2]):.0f} deg{by}"
    if will_move:
        return f"{head}; going to the best reachable waypoint"
    why = getattr(result, "nav_reason", None)
    return f"{head}; {why}" if why else head


def with_option_ids(options: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The options of a question, each with its `option_id`: the one grounding gave it, else the
    node id it names, the frame it reads, else its number from 1; unique within the question."""
    out, seen = [], set()
    for k, o in enumerate(options, 1):
        oid = str(o.get("option_id") or o.get("id") or o.get("frame") or k)
        if oid in seen:
            oid = f"{oid}#{k}"
        seen.add(oid)
        out.append({**o, "option_id": oid})
    return out


def grounding_result_doc(cmd: Any, status: str, message: str, result: Any = None, *, kind: str | None = None,
                         will_move: bool = False, candidates: list | None = None,
                         robot_pose: tuple[float, float, float] | None = None, graph_version: int | None = None,
                         elapsed_ms: float | None = None, ledger: bool = False, clarification: Any = None,
                         answer_to: dict[str, Any] | None = None) -> dict[str, Any]:
    """The `mapg-grounding-result/1` record (see the module doc); `result` is a GroundingResult or None,
    `clarification` the open question it asks (nodes/clarify.Pending) or None."""
    if result is not None:
        doc = result.to_json()
        timings = dict(result.ledger.timings_ms)
        if not ledger:
            doc.pop("ledger", None)
    else:
        doc = {"query": cmd.text, **_EMPTY}
        timings = {}
    doc.update({"schema": GROUNDING_SCHEMA, "command_id": cmd.id, "stamp_ns": int(cmd.recv_ns), "source": cmd.source,
                "status": status, "kind": kind, "message": message, "will_move": bool(will_move),
                "candidates": [[round(c.x, 4), round(c.y, 4), round(float(c.yaw), 6)] for c in candidates or []],
                "robot_pose": _r(robot_pose, 6), "graph_version": graph_version,
                "elapsed_ms": None if elapsed_ms is None else round(elapsed_ms, 3),
                "timings_ms": {k: round(float(v), 3) for k, v in timings.items()},
                "options": with_option_ids(doc.get("options") or []),
                "clarification_id": None if clarification is None else clarification.id,
                "clarification_subject": None if clarification is None else clarification.subject,
                "clarification_expires_ns": None if clarification is None else clarification.expires_ns,
                "answer_to": answer_to})
    if status == "error":
        doc["error"] = message
    return doc


def plan_result_doc(status: str, message: str, *, command_id: str | None, goal_stamp_ns: int,
                    plan: Any = None, trajectory: Any = None, trajectory_stamp_ns: int | None = None,
                    plan_ms: float | None = None, smooth_ms: float | None = None, total_ms: float | None = None,
                    waited_ms: float | None = None, received_ns: int | None = None,
                    start_xyyaw: Any = None, start_velocity: Any = None, pose_age_s: float | None = None,
                    tried: list | None = None, replan: str | None = None) -> dict[str, Any]:
    """The `mapg-plan-result/1` record (see the module doc); `plan` a PlanResult, `trajectory` a Trajectory."""
    rnd = (lambda v: None if v is None else round(float(v), 3))
    tried = tried if tried is not None else (plan.tried if plan is not None else [])
    return {"schema": PLAN_SCHEMA, "command_id": command_id, "goal_stamp_ns": int(goal_stamp_ns),
            "trajectory_stamp_ns": trajectory_stamp_ns, "status": status, "message": message,
            "received_ns": None if received_ns is None else int(received_ns), "waited_ms": rnd(waited_ms), "plan_ms": rnd(plan_ms), "smooth_ms": rnd(smooth_ms), "total_ms": rnd(total_ms),
            "goal_index": None if plan is None else plan.goal_index,
            "goal_xyyaw": None if plan is None else _r(plan.goal_xyyaw, 6),
            "tried": [{"goal": _r(g), "reason": r} for g, r in tried],
            "start_xyyaw": _r(start_xyyaw, 6), "start_velocity": _r(start_velocity),
            "pose_age_s": rnd(pose_age_s), "length_m": None if plan is None else round(plan.length_m, 4),
            "duration_s": None if trajectory is None else round(trajectory.duration, 4),
            "points": None if plan is None else int(len(plan.path_xyyaw)),
            "notes": [] if plan is None else list(plan.notes), "replan": replan,
            "narrow": None if plan is None else bool(plan.narrow)}
