"""A NavigateToPose action client over rmw_zenoh's keys (no rclpy), as rcl_action + rmw_zenoh do it.

rcl_action (names.c) makes an action `<a>` out of three services and two topics:
`<a>/_action/send_goal`, `<a>/_action/get_result`, `<a>/_action/cancel_goal` and
`<a>/_action/feedback` (reliable, volatile, depth 10), `<a>/_action/status` (default_qos.h: reliable,
transient_local, keep_last 1). rmw_zenoh (rmw_client_data.cpp `ClientData::make` / `send_request`)
turns a service client into
- a Zenoh querier on `<domain>/<service>/<pkg>::action::dds_::<A>_SendGoal_/RIHS01_<service hash>`
  (the type name without `Request_`; target ALL_COMPLETE, consolidation NONE; get_result waits without
  a timeout, the others 10 s),
- a liveliness token of kind `SC`, whose XXH3 hash is the gid,
- a request = the request's CDR with the 33-byte attachment (sequence number from 1, source time,
  gid); the server's reply (rmw_service_data.cpp `send_response`) carries the response CDR and an
  attachment with the same sequence number and the client's gid.
The feedback and status topics are ordinary rmw_zenoh topics (the Bus).
With `robot.namespace` the action's names resolve under it as every topic's do (bus/namespace.py):
`/navigate_to_pose` on a bus in /robot1 is `/robot1/navigate_to_pose`, what Nav2 launched with
`namespace:=robot1` serves (key `<domain>/robot1/navigate_to_pose/_action/send_goal/...`, the
namespace segment `%robot1` in the tokens); another robot's Nav2 is never asked.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import threading
import time
from collections.abc import Callable
from typing import Any

from mapg_robot.bus.keys import DURABILITY_TRANSIENT_LOCAL, Attachment, EntityKind, QosProfile, endpoint_liveliness_key, entity_gid, topic_key
from mapg_robot.errors import MapgError
from mapg_robot.msgs import nav2_action as na

log = logging.getLogger(__name__)
SERVICE_QOS = QosProfile()  # rmw_qos_profile_services_default: reliable, volatile, keep_last 10
STATUS_QOS = QosProfile(durability=DURABILITY_TRANSIENT_LOCAL, depth=1)
FEEDBACK_QOS = QosProfile()


@dataclasses.dataclass(frozen=True)
class GoalAnswer:
    goal_id: bytes
    accepted: bool
    stamp_ns: int


@dataclasses.dataclass(frozen=True)
class GoalResult:
    goal_id: bytes
    status: int  # action_msgs/GoalStatus
    error_code: int
    error_msg: str

    @property
    def status_name(self) -> str:
        return na.STATUS_NAMES.get(self.status, str(self.status))


class _ServiceClient:
    """One rmw_zenoh service client: querier + SC token; `call(request)` -> response CDR."""

    def __init__(self, bus: Any, service: str, srv_type: str, variant: str, timeout_s: float | None):
        import zenoh

        c = bus.config
        service = bus.resolve(service)  # under the robot's namespace: /robot1/navigate_to_pose/_action/...
        self.name, self.srv_type, self.variant = service, srv_type, variant
        self.type_hash = na.type_hash(srv_type, variant)
        self.key = topic_key(c.domain_id, service, srv_type, self.type_hash)
        eid = bus._new_entity_id()
        self.token_key = endpoint_liveliness_key(c.domain_id, bus.zid, bus.node_id, eid, EntityKind.CLIENT,
                                                 c.namespace, c.node_name, service, srv_type, self.type_hash,
                                                 SERVICE_QOS)
        self.gid = entity_gid(self.token_key)
        self._seq = 0
        self._lock = threading.Lock()
        timeout = timeout_s if timeout_s is not None else 10 * 365 * 86400.0  # get_result: "no timeout"
        try:
            self._querier = bus.session.declare_querier(self.key, target=zenoh.QueryTarget.ALL_COMPLETE,
                                                        consolidation=zenoh.ConsolidationMode.NONE, timeout=timeout)
            self._token = bus.session.liveliness().declare_token(self.token_key)
        except zenoh.ZError as exc:
            raise MapgError(f"could not declare the service client of '{service}': {exc}") from exc

    def call(self, request_cdr: bytes, cancel: threading.Event | None = None) -> bytes:
        """Send one request and return the first valid reply's CDR; MapgError on an error reply or when
        no server replies before the querier's timeout."""
        with self._lock:
            self._seq += 1
            seq = self._seq
        att = Attachment(seq, time.time_ns(), self.gid).to_bytes()
        replies = self._querier.get(payload=request_cdr, attachment=att)
        for reply in replies:
            if cancel is not None and cancel.is_set():
                break
            if reply.ok is None:
                raise MapgError(f"the '{self.name}' service answered with an error: {reply.err.payload.to_string()}")
            sample = reply.ok
            if sample.attachment is not None:
                try:
                    back = Attachment.from_bytes(sample.attachment.to_bytes())
                    if back.sequence_number != seq:
                        continue  # another request's reply
                except MapgError as exc:
                    log.debug("reply on %s: %s", self.name, exc)
            return sample.payload.to_bytes()
        raise MapgError(f"no reply from the '{self.name}' service")

    def close(self) -> None:
        for h in (self._token, self._querier):
            try:
                h.undeclare()
            except Exception as exc:  # session closing
                log.debug("service client entity not undeclared: %s", exc)


class NavigateToPoseClient:
    """The NavigateToPose action of `action_name` on `bus` (see the module docstring).

    `on_feedback(goal_id, feedback_msg)` and `on_status(goal_id, status)` run on Zenoh threads."""

    def __init__(self, bus: Any, action_name: str = "/navigate_to_pose", variant: str = "jazzy",
                 call_timeout_s: float = 10.0, on_feedback: Callable[[bytes, Any], None] | None = None,
                 on_status: Callable[[bytes, int], None] | None = None):
        na.ensure_registered()
        self.bus, self.action, self.variant = bus, bus.resolve(action_name.rstrip("/")), variant
        self.on_feedback, self.on_status = on_feedback, on_status
        a = self.action
        self._send = _ServiceClient(bus, f"{a}/_action/send_goal", na.SEND_GOAL, variant, call_timeout_s)
        self._result = _ServiceClient(bus, f"{a}/_action/get_result", na.GET_RESULT, variant, None)
        self._cancel = _ServiceClient(bus, f"{a}/_action/cancel_goal", na.CANCEL_GOAL, variant, call_timeout_s)
        self._subs = [bus.subscribe_cdr(f"{a}/_action/feedback", na.FEEDBACK_MESSAGE, self._on_feedback, FEEDBACK_QOS),
                      bus.subscribe_cdr(f"{a}/_action/status", na.GOAL_STATUS_ARRAY, self._on_status, STATUS_QOS)]
        self.closing = threading.Event()

    @property
    def services(self) -> dict[str, str]:
        """role -> fully qualified service name."""
        return {"send_goal": self._send.name, "get_result": self._result.name, "cancel_goal": self._cancel.name}

    def send_goal(self, pose_stamped: Any, behavior_tree: str = "") -> GoalAnswer:
        """Send a goal; returns whether Nav2 accepted it. MapgError when no server replies."""
        goal_id = os.urandom(16)
        req = na.goal_request(goal_id, pose_stamped, behavior_tree, self.variant)
        resp = na.deserialize(self._send.call(na.serialize(req, f"{na.SEND_GOAL}_Request", self.variant)),
                              f"{na.SEND_GOAL}_Response", self.variant)
        stamp = int(resp.stamp.sec) * 10**9 + int(resp.stamp.nanosec)
        return GoalAnswer(goal_id, bool(resp.accepted), stamp)

    def get_result(self, goal_id: bytes) -> GoalResult:
        """Block until Nav2 sends the goal's result (rcl_action answers get_result when the goal ends)."""
        req = na.cls(f"{na.GET_RESULT}_Request", self.variant)(goal_id=na.uuid_msg(goal_id, self.variant))
        cdr = self._result.call(na.serialize(req, f"{na.GET_RESULT}_Request", self.variant), self.closing)
        resp = na.deserialize(cdr, f"{na.GET_RESULT}_Response", self.variant)
        r = resp.result
        return GoalResult(goal_id, int(resp.status), int(getattr(r, "error_code", 0)), str(getattr(r, "error_msg", "")))

    def cancel(self, goal_id: bytes | None = None) -> tuple[int, int]:
        """Cancel one goal (None: every goal); (return code, goals canceling)."""
        req = na.cancel_request(goal_id, self.variant)
        resp = na.deserialize(self._cancel.call(na.serialize(req, f"{na.CANCEL_GOAL}_Request", self.variant)),
                              f"{na.CANCEL_GOAL}_Response", self.variant)
        return int(resp.return_code), len(resp.goals_canceling)

    def _on_feedback(self, cdr: bytes, _info: Any) -> None:
        if self.on_feedback is None:
            return
        try:
            msg = na.deserialize(cdr, na.FEEDBACK_MESSAGE, self.variant)
        except Exception as exc:  # a foreign or broken sample: skip it
            log.warning("undecodable NavigateToPose feedback: %s", exc)
            return
        self.on_feedback(bytes(msg.goal_id.uuid), msg.feedback)

    def _on_status(self, cdr: bytes, _info: Any) -> None:
        if self.on_status is None:
            return
        try:
            msg = na.deserialize(cdr, na.GOAL_STATUS_ARRAY, self.variant)
        except Exception as exc:
            log.warning("undecodable action status: %s", exc)
            return
        for st in msg.status_list:
            self.on_status(bytes(st.goal_info.goal_id.uuid), int(st.status))

    def close(self) -> None:
        self.closing.set()
        for s in self._subs:
            s.close()
        for c in (self._send, self._result, self._cancel):
            c.close()
