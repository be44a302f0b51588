"""A fake Nav2 at the protocol level: what bt_navigator looks like on an rmw_zenoh bus.

It serves the NavigateToPose action's keys as rmw_zenoh would (three Zenoh queryables, `complete`,
each with an `SS` liveliness token carrying the service type hash; replies carry the request's
sequence number and the client's gid in the 33-byte attachment), publishes `_action/feedback` and
the transient_local `_action/status`, and optionally subscribes to `/goal_pose`. The test scripts
it: `accept`, then `feedback(d)` / `finish(status, error_code)` as Nav2 would, and waits on events.
"""

from __future__ import annotations

import json
import threading
import time
from typing import Any

from mapg_robot.bus.keys import Attachment, EntityKind, LATCHED_QOS, QosProfile, endpoint_liveliness_key, topic_key
from mapg_robot.msgs import nav2_action as na


class FakeNav2:
    def __init__(self, bus, action: str = "/navigate_to_pose", serve_action: bool = True,
                 goal_topic: str | None = None, accept: bool = True, variant: str = "jazzy",
                 send_goal_hash: str | None = None):
        na.ensure_registered()
        self.bus, self.action, self.accept, self.variant = bus, action, accept, variant
        self.send_goal_hash = send_goal_hash  # another Nav2's goal definition
        self.goals: list[tuple[bytes, Any]] = []  # (goal id, NavigateToPose_Goal)
        self.topic_goals: list[Any] = []
        self.cancels: list[bytes] = []
        self.goal_event, self.result_asked, self.cancel_event = threading.Event(), threading.Event(), threading.Event()
        self.topic_event = threading.Event()
        self._result_queries: dict[bytes, Any] = {}
        self._lock = threading.Lock()
        self._handles: list[Any] = []
        if serve_action:
            for name, srv, handler in (("send_goal", na.SEND_GOAL, self._on_send_goal),
                                       ("get_result", na.GET_RESULT, self._on_get_result),
                                       ("cancel_goal", na.CANCEL_GOAL, self._on_cancel)):
                self._serve(f"{action}/_action/{name}", srv, handler)
            self.feedback_pub = bus.publisher(f"{action}/_action/feedback", na.FEEDBACK_MESSAGE)
            self.status_pub = bus.publisher(f"{action}/_action/status", na.GOAL_STATUS_ARRAY, LATCHED_QOS)
        if goal_topic is not None:
            bus.subscribe(goal_topic, "geometry_msgs/msg/PoseStamped", self._on_topic_goal)

    # ---------------------------------------------------------------- rmw_zenoh service server
    def _serve(self, service: str, srv: str, handler) -> None:
        service = self.bus.resolve(service)  # in the fake's namespace (bt_navigator launched with namespace:=)
        c, h = self.bus.config, na.type_hash(srv, self.variant)
        if srv == na.SEND_GOAL and self.send_goal_hash:
            h = self.send_goal_hash
        key = topic_key(c.domain_id, service, srv, h)
        token = endpoint_liveliness_key(c.domain_id, self.bus.zid, self.bus.node_id, self.bus._new_entity_id(),
                                        EntityKind.SERVICE, c.namespace, c.node_name, service, srv, h, QosProfile())
        self._handles.append(self.bus.session.declare_queryable(key, lambda q: handler(q, key), complete=True))
        self._handles.append(self.bus.session.liveliness().declare_token(token))

    @staticmethod
    def _reply(query, key: str, cdr: bytes) -> None:
        att = Attachment.from_bytes(query.attachment.to_bytes())
        query.reply(key, cdr, attachment=Attachment(att.sequence_number, time.time_ns(), att.source_gid).to_bytes())
        query.drop()

    def _on_send_goal(self, query, key: str) -> None:
        req = na.deserialize(query.payload.to_bytes(), f"{na.SEND_GOAL}_Request", self.variant)
        gid = bytes(req.goal_id.uuid)
        with self._lock:
            self.goals.append((gid, req.goal))
        t = na.cls("builtin_interfaces/msg/Time", self.variant)(sec=int(time.time()), nanosec=0)
        resp = na.cls(f"{na.SEND_GOAL}_Response", self.variant)(accepted=self.accept, stamp=t)
        self._reply(query, key, na.serialize(resp, f"{na.SEND_GOAL}_Response", self.variant))
        if self.accept:
            self.status(gid, na.STATUS_EXECUTING)
        self.goal_event.set()

    def _on_get_result(self, query, key: str) -> None:  # answered later, when the goal ends (as rcl_action)
        req = na.deserialize(query.payload.to_bytes(), f"{na.GET_RESULT}_Request", self.variant)
        with self._lock:
            self._result_queries[bytes(req.goal_id.uuid)] = (query, key)
        self.result_asked.set()

    def _on_cancel(self, query, key: str) -> None:
        req = na.deserialize(query.payload.to_bytes(), f"{na.CANCEL_GOAL}_Request", self.variant)
        gid = bytes(req.goal_info.goal_id.uuid)
        with self._lock:
            self.cancels.append(gid)
        resp = na.cls(f"{na.CANCEL_GOAL}_Response", self.variant)(return_code=0, goals_canceling=[req.goal_info])
        self._reply(query, key, na.serialize(resp, f"{na.CANCEL_GOAL}_Response", self.variant))
        self.cancel_event.set()
        if gid in self._result_queries:
            self.finish(gid, na.STATUS_CANCELED)

    def _on_topic_goal(self, msg, _info) -> None:
        self.topic_goals.append(msg)
        self.topic_event.set()

    # ---------------------------------------------------------------- what Nav2 says while it drives
    def status(self, gid: bytes, status: int) -> None:
        C = lambda n: na.cls(n, self.variant)  # noqa: E731
        info = C("action_msgs/msg/GoalInfo")(goal_id=na.uuid_msg(gid, self.variant),
                                             stamp=C("builtin_interfaces/msg/Time")(sec=0, nanosec=0))
        self.status_pub.publish(C(na.GOAL_STATUS_ARRAY)(status_list=[C("action_msgs/msg/GoalStatus")(
            goal_info=info, status=status)]))

    def feedback(self, gid: bytes, distance: float, pose_stamped: Any) -> None:
        C = lambda n: na.cls(n, self.variant)  # noqa: E731
        D = C("builtin_interfaces/msg/Duration")
        fb = C(f"{na.NAV_TO_POSE}_Feedback")(current_pose=pose_stamped, navigation_time=D(sec=1, nanosec=0),
                                              estimated_time_remaining=D(sec=int(distance / 0.5), nanosec=0),
                                              number_of_recoveries=0, distance_remaining=distance)
        self.feedback_pub.publish(C(na.FEEDBACK_MESSAGE)(goal_id=na.uuid_msg(gid, self.variant), feedback=fb))

    def finish(self, gid: bytes, status: int, error_code: int = 0, error_msg: str = "") -> None:
        """Answer the waiting get_result (the client asks right after the goal is accepted)."""
        with self._lock:
            query, key = self._result_queries.pop(gid)
        fields = {"error_code": error_code, **({"error_msg": error_msg} if self.variant == "kilted" else {})}
        result = na.cls(f"{na.NAV_TO_POSE}_Result", self.variant)(**fields)
        resp = na.cls(f"{na.GET_RESULT}_Response", self.variant)(status=status, result=result)
        self.status(gid, status)
        self._reply(query, key, na.serialize(resp, f"{na.GET_RESULT}_Response", self.variant))

    def close(self) -> None:
        for h in self._handles:
            try:
                h.undeclare()
            except Exception:
                pass


class States:
    """mapg-control-state/1 records from the bridge, waitable."""

    def __init__(self):
        self.docs: list[dict] = []
        self.cond = threading.Condition()

    def __call__(self, msg, _info) -> None:
        with self.cond:
            self.docs.append(json.loads(msg.data))
            self.cond.notify_all()

    def wait(self, pred, timeout_s: float = 30.0) -> dict:
        with self.cond:
            ok = self.cond.wait_for(lambda: any(pred(d) for d in self.docs), timeout_s)
            assert ok, f"no such state; got {[(d['status'], d['reason']) for d in self.docs]}"
            return next(d for d in self.docs if pred(d))
