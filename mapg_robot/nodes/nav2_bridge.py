"""The Nav2 bridge node: grounded goals go to an existing Nav2 instead of our planner and follower.

`mapg run --nav2` (or `nav2.enabled: true`) runs mapping + grounding + this node; the planner and
control nodes stay off, so only Nav2 drives the base and nothing of ours publishes /cmd_vel.

Inputs: the grounding node's result topic (a result with `will_move` and candidates: the first is
the nav pose, in the map frame), `grounding_node.stop_topic` and `cancel_topic`.
Outputs (`nav2` section):
- mode `action`: the NavigateToPose action `nav2.action_name` (nav2/action_client.py), the goal's
  progress from its feedback (distance remaining, ETA, recoveries) and its end from get_result;
  stop / cancel cancel the goal (cancel_goal service);
- mode `goal_pose`: geometry_msgs/PoseStamped on `nav2.goal_topic` (what RViz's "Nav2 Goal" sends
  bt_navigator); Nav2 says nothing back on that topic, so the state stays "sent";
- `nav2.state_topic` (the control node's state topic by default): mapg-control-state/1 records with
  `source: "nav2"`, status starting | moving | arrived | cancelled | stopped | error | sent | idle,
  one-sentence `reason`, `progress` (1 - distance remaining / first distance remaining), the
  command id and a `nav2` block (mode, goal_id, Nav2 status accepted / executing / succeeded /
  aborted / canceled, distance_remaining_m, estimated_time_remaining_s, recoveries, error_code,
  error_msg); the node's DiagnosticArray status says the same.

Nav2 that does not answer (no action server or no subscriber on goal_topic in the graph within
`nav2.answer_timeout_s`, or no reply to send_goal): the command's state is "error" with one
sentence, the node's status is ERROR, and nothing moves (this node never publishes velocities).
Header stamp of the goal pose is 0 (tf2: the latest transform), frame `robot.frames.map`.
With `robot.namespace` (/robot1) the action, goal_topic and every other name resolve under it
(/robot1/navigate_to_pose, /robot1/goal_pose): the bridge finds, asks and cancels its own robot's
Nav2 only; another robot's bt_navigator in the same domain is not in its graph lookups.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from typing import Any

from mapg_robot.bus.keys import EVENT_QOS
from mapg_robot.errors import MapgError
from mapg_robot.msgs.nav import string_msg
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.nodes.base import ERROR, OK, WARN, Node, NodeStatus
from mapg_robot.nodes.work import WorkQueue

log = logging.getLogger(__name__)
STRING, POSE_STAMPED = "std_msgs/msg/String", "geometry_msgs/msg/PoseStamped"
STATE_SCHEMA = "mapg-control-state/1"
ERROR_HOLD_S = 10.0


class Nav2Bridge(Node):
    """See the module docstring."""

    def __init__(self, cfg, bus=None):
        from mapg_robot.nav2.graph import RosGraph

        n2, gn = cfg.nav2, cfg.grounding_node
        super().__init__("nav2", bus=bus, bus_config=cfg.bus, status_topic=n2.status_topic, status_hz=n2.status_hz)
        self.cfg, self.n2, self.frame = cfg, n2, cfg.robot.frames.map
        # this robot's Nav2: the names under robot.namespace (/robot1/navigate_to_pose), as the bus resolves them
        self.action, self.goal_topic = self.bus.resolve(n2.action_name.rstrip("/")), self.bus.resolve(n2.goal_topic)
        self.graph = RosGraph(self.bus)
        self.client = None  # NavigateToPoseClient, made on the first action goal (variant from the graph)
        self.jobs = WorkQueue(16)
        self._lock = threading.Lock()
        self.goal_id: bytes | None = None
        self.state: dict[str, Any] = self._new_state("idle", "no goal yet")
        self.sent = self.succeeded = self.failed = self.cancelled = 0
        self.last_error: str | None = None
        self.last_error_s = 0.0
        self.state_pub = self.bus.publisher(n2.state_topic, STRING, EVENT_QOS)
        self.goal_pub = self.bus.publisher(n2.goal_topic, POSE_STAMPED) if n2.mode in ("goal_pose", "both") else None
        self._subs.append(self.bus.subscribe_cdr(gn.result_topic, STRING, self._on_result, EVENT_QOS))
        self._subs.append(self.bus.subscribe_cdr(gn.stop_topic, gn.stop_msgtype,
                                                 lambda _c, _i: self.jobs.put(("stop", "stop")), EVENT_QOS))
        self._subs.append(self.bus.subscribe_cdr(gn.cancel_topic, STRING, self._on_cancel, EVENT_QOS))
        self.thread(self._work, "worker")
        self.every(n2.state_hz, self._tick, "state")

    # ---------------------------------------------------------------- Zenoh callbacks
    def _on_result(self, cdr: bytes, _info: Any) -> None:
        try:
            doc = json.loads(deserialize(cdr, STRING).data)
        except Exception:
            log.warning("a grounding result that is not JSON was ignored")
            return
        if isinstance(doc, dict) and doc.get("status") == "grounded" and doc.get("will_move") and doc.get("candidates"):
            self.jobs.put(("goal", doc))

    def _on_cancel(self, cdr: bytes, _info: Any) -> None:
        try:
            reason = deserialize(cdr, STRING).data
        except Exception:
            reason = "cancel"
        self.jobs.put(("cancel", reason))

    # ---------------------------------------------------------------- worker
    def _work(self) -> None:
        while not self.stop_event.is_set():
            got = self.jobs.get(timeout_s=0.1)
            if got is None:
                continue
            kind, item = got[0]
            try:
                if kind == "goal":
                    self._goal(item)
                else:
                    self._halt(kind, item)
            except MapgError as exc:
                self._fail(str(exc))

    def _goal(self, doc: dict[str, Any]) -> None:
        x, y, yaw = (float(v) for v in doc["candidates"][0])
        with self._lock:
            self.goal_id = None
            self.state = self._new_state("starting", f"handing the goal x={x:.2f}, y={y:.2f} to Nav2",
                                         command_id=doc.get("command_id"), goal_stamp_ns=doc.get("stamp_ns"),
                                         goal_xyyaw=[round(x, 4), round(y, 4), round(yaw, 6)])
        self.publish_state()
        from mapg_robot.nodes.goal_msgs import goal_pose_msg

        pose = goal_pose_msg((x, y, yaw), 0, self.frame)
        if self.n2.mode in ("goal_pose", "both"):
            self._send_topic(pose)
        if self.n2.mode in ("action", "both"):
            self._send_action(pose)

    def _send_topic(self, pose: Any) -> None:
        t = self.goal_topic
        if not self.graph.wait_for(lambda: self.graph.find("MS", t), self.n2.answer_timeout_s):
            raise MapgError(f"Nav2 does not answer: nothing subscribes to {t} (bt_navigator) within "
                            f"{self.n2.answer_timeout_s:g} s; the goal was not sent and nothing moves")
        self.goal_pub.publish(pose)
        self.sent += 1
        if self.n2.mode == "goal_pose":
            self._update("sent", f"goal sent to Nav2 on {t}; Nav2 reports no progress on that topic")

    def _ensure_client(self):
        from mapg_robot.msgs import nav2_action as na
        from mapg_robot.nav2.action_client import NavigateToPoseClient

        a = self.action
        send = f"{a}/_action/send_goal"
        found = self.graph.wait_for(lambda: self.graph.find("SS", send), self.n2.answer_timeout_s)
        if not found:
            raise MapgError(f"Nav2 does not answer: no NavigateToPose action server on {a} within "
                            f"{self.n2.answer_timeout_s:g} s (is bt_navigator active in domain "
                            f"{self.bus.config.domain_id}?); the goal was not sent and nothing moves")
        ours = na.type_hash(na.SEND_GOAL)
        theirs = sorted({i.type_hash for i in found} - {ours})
        if theirs and len(theirs) == len({i.type_hash for i in found}):
            raise MapgError(f"Nav2's {send} has type hash {theirs[0][:19]}..., ours {ours[:19]}...: its "
                            f"NavigateToPose goal is not Jazzy's or Kilted's, so the goal was not sent and nothing moves")
        variant = self.n2.variant
        if variant == "auto":
            res = self.graph.wait_for(lambda: self.graph.find("SS", f"{a}/_action/get_result"), 1.0)
            hashes = {i.type_hash for i in res or []}
            variant = next((v for h in hashes if (v := na.variant_of_result_hash(h))), None) or "jazzy"
            if hashes and variant == "jazzy" and not any(na.variant_of_result_hash(h) for h in hashes):
                log.warning("Nav2's get_result hash %s is neither Jazzy's nor Kilted's; trying Jazzy", hashes)
        if self.client is not None and self.client.variant == variant:
            return self.client
        if self.client is not None:
            self.client.close()
        self.client = NavigateToPoseClient(self.bus, a, variant, self.n2.answer_timeout_s,
                                           on_feedback=self._on_feedback, on_status=self._on_status)
        return self.client

    def _send_action(self, pose: Any) -> None:
        client = self._ensure_client()
        try:
            ans = client.send_goal(pose, self.n2.behavior_tree)
        except MapgError as exc:
            raise MapgError(f"Nav2 does not answer: {exc} within {self.n2.answer_timeout_s:g} s; nothing moves") from exc
        self.sent += 1
        if not ans.accepted:
            raise MapgError(f"Nav2 rejected the goal (NavigateToPose on {client.action}); nothing moves")
        with self._lock:
            self.goal_id = ans.goal_id
            self.state["nav2"].update(goal_id=ans.goal_id.hex(), status="accepted")
        self._update("moving", "Nav2 accepted the goal")
        threading.Thread(target=self._wait_result, args=(client, ans.goal_id), daemon=True,
                         name="nav2-result").start()

    def _wait_result(self, client, goal_id: bytes) -> None:
        try:
            res = client.get_result(goal_id)
        except MapgError as exc:
            if not client.closing.is_set() and self.goal_id == goal_id:
                self._fail(f"Nav2 did not send the goal's result: {exc}")
            return
        with self._lock:
            if self.goal_id != goal_id:  # pre-empted by a newer goal (or stopped)
                return
            self.state["nav2"].update(status=res.status_name, error_code=res.error_code, error_msg=res.error_msg)
            self.goal_id = None  # ended: nothing left to cancel
        why = f" (error code {res.error_code}{': ' + res.error_msg if res.error_msg else ''})" if res.error_code else ""
        if res.status_name == "succeeded":
            self.succeeded += 1
            with self._lock:
                self.state["progress"] = 1.0
            self._update("arrived", "Nav2 reached the goal")
        elif res.status_name == "canceled":
            self.cancelled += 1
            self._update("cancelled", f"Nav2 cancelled the goal{why}")
        else:
            self._fail(f"Nav2 {res.status_name} the goal{why}")

    def _halt(self, kind: str, reason: str) -> None:
        with self._lock:
            goal = self.goal_id
            self.goal_id = None
        active = self.state["status"] in ("starting", "moving", "sent")
        if self.client is not None and (goal is not None or self.n2.mode == "goal_pose"):
            try:
                self.client.cancel(goal)
            except MapgError as exc:
                self._fail(f"Nav2 did not confirm the cancel: {exc}")
                return
        elif self.n2.mode == "goal_pose" and active:
            self._update("stopped" if kind == "stop" else "cancelled",
                         f"{reason}: goals sent on {self.goal_topic} cannot be cancelled there")
            return
        if active:
            self.cancelled += 1
            self._update("stopped" if kind == "stop" else "cancelled", f"{reason}: Nav2's goal cancelled")

    # ---------------------------------------------------------------- feedback, state
    def _on_feedback(self, goal_id: bytes, fb: Any) -> None:
        with self._lock:
            if goal_id != self.goal_id:
                return
            n = self.state["nav2"]
            d = float(fb.distance_remaining)
            n.update(distance_remaining_m=round(d, 3), recoveries=int(fb.number_of_recoveries),
                     estimated_time_remaining_s=round(fb.estimated_time_remaining.sec
                                                      + 1e-9 * fb.estimated_time_remaining.nanosec, 3),
                     navigation_time_s=round(fb.navigation_time.sec + 1e-9 * fb.navigation_time.nanosec, 3),
                     feedbacks=n.get("feedbacks", 0) + 1)
            n.setdefault("first_distance_m", d)
            d0 = n["first_distance_m"]
            self.state["progress"] = round(max(0.0, min(1.0, 1.0 - d / d0)), 4) if d0 > 1e-6 else None
            self.state["reason"] = f"Nav2 is driving: {d:.2f} m to go"

    def _on_status(self, goal_id: bytes, status: int) -> None:
        from mapg_robot.msgs.nav2_action import STATUS_NAMES

        with self._lock:
            if goal_id == self.goal_id and self.state["nav2"].get("status") in ("accepted", "executing"):
                self.state["nav2"]["status"] = STATUS_NAMES.get(status, str(status))

    def _new_state(self, status: str, reason: str, **extra: Any) -> dict[str, Any]:
        return {"schema": STATE_SCHEMA, "source": "nav2", "status": status, "reason": reason, "progress": None,
                "command_id": None, "goal_stamp_ns": None, "goal_xyyaw": None, **extra,
                "nav2": {"mode": self.n2.mode, "action": self.action, "goal_id": None, "status": None}}

    def _update(self, status: str, reason: str) -> None:
        with self._lock:
            self.state.update(status=status, reason=reason)
        self.publish_state()

    def _fail(self, message: str) -> None:
        self.failed += 1
        self.last_error, self.last_error_s = message, time.monotonic()
        with self._lock:
            self.goal_id = None
        self._update("error", message)

    def _tick(self) -> None:
        if self.state["status"] in ("starting", "moving"):
            self.publish_state()

    def publish_state(self) -> None:
        with self._lock:
            doc = {**self.state, "stamp_ns": time.time_ns(), "nav2": dict(self.state["nav2"])}
        try:
            self.state_pub.publish(string_msg(json.dumps(doc, separators=(",", ":"))))
        except MapgError as exc:  # the bus is closing
            log.debug("nav2 state not published: %s", exc)

    def status(self) -> NodeStatus:
        with self._lock:
            st = dict(self.state)
            n = dict(st["nav2"])
        values = {"status": st["status"], "progress": st["progress"], "goals_sent": self.sent,
                  "succeeded": self.succeeded, "failed": self.failed, "cancelled": self.cancelled,
                  "nav2_status": n.get("status"), "distance_remaining_m": n.get("distance_remaining_m"),
                  "mode": self.n2.mode}
        if self.failure:
            return NodeStatus(ERROR, self.failure, values)
        if self.last_error is not None and time.monotonic() - self.last_error_s < ERROR_HOLD_S:
            return NodeStatus(ERROR, self.last_error, values)
        if st["status"] in ("cancelled", "stopped"):
            return NodeStatus(WARN, st["reason"], values)
        return NodeStatus(OK, st["reason"], values)

    def close(self, join_timeout_s: float = 5.0) -> None:
        if not self._closed:
            self.stop()
            if self.client is not None:
                if self.goal_id is not None:  # the process ends: Nav2 stops the base it was driving for us
                    try:
                        self.client.cancel(self.goal_id)
                    except MapgError as exc:
                        log.warning("Nav2's goal was not cancelled at shutdown: %s", exc)
                self.client.close()
            self.graph.close()
        super().close(join_timeout_s)
