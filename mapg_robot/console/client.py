"""ConsoleClient: what an operator console needs from the bus, with no UI code.

    client = ConsoleClient(bus, cfg)          # cfg: AppConfig; topics from its mapping/grounding/planner/control_node
    client.on("path", lambda kind, value: ...)  # hooks run on Zenoh threads: keep them short
    reply = client.send_command("go one meter in front of the sofa")
    if reply["status"] == "clarification" and reply["clarification_id"]:   # "there are 4 chairs — ...?"
        reply = client.answer(reply["clarification_id"], reply["options"][0]["option_id"])
    client.stop("operator pressed STOP")
    client.latest.path_xyyaw                   # newest value of every stream, always readable
    client.close()

Kinds passed to the hooks (and fields of `client.latest`): "map" (GridView), "pose" ((3,) x, y,
yaw in map, m / rad), "goal_density" (GridView, 0..100), "goal_pose" ((3,)), "goal_candidates"
((K, 3) x, y, yaw: nav pose first, then the top-k waypoints), "path" ((N, 3)), "trajectory"
(TrajectoryView), "control_state" (dict), "grounding_result" (dict), "plan_result" (dict),
"status" ((node name, NodeHealth)), "scene_graph" (mapg-scene-graph/1 dict), "reset" (one sentence:
a new run or a new map frame cleared the map session's fields, console/mapsession.py). The value types
are console/views.py's; `answer_command` (an answer as a rewritten command) is console/answers.py's.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from mapg_robot.bus.keys import DEFAULT_QOS, EVENT_QOS, LATCHED_QOS
from mapg_robot.bus.session import Bus
from mapg_robot.bus.types import SampleInfo
from mapg_robot.console.mapsession import clear_session, frame_change
from mapg_robot.console.views import GridView, Latest, NodeHealth, TrajectoryView, json_doc, poses_xyyaw
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)

Hook = Callable[[str, Any], None]
NOT_REACHABLE = "the robot is not reachable; the command was not sent"
KINDS = ("map", "pose", "goal_density", "goal_pose", "goal_candidates", "path", "trajectory", "control_state",
         "grounding_result", "plan_result", "status", "scene_graph", "reset")


class ConsoleClient:
    """Commands, stop and live state for a console, over an open `Bus` (not owned, not closed here)."""

    def __init__(self, bus: Bus, cfg: Any, clock: Callable[[], float] = time.time):
        from mapg_robot.msgs.nav import occupancy_grid_to_numpy

        self.bus, self.cfg = bus, cfg
        m, g, p, c = cfg.mapping_node, cfg.grounding_node, cfg.planner_node, cfg.control_node
        self.latest = Latest()
        self._hooks: list[tuple[frozenset[str] | None, Hook]] = []
        self._lock = threading.Lock()
        self._graph_lock = threading.Lock()
        self._stop_pub = bus.publisher(g.stop_topic, g.stop_msgtype, EVENT_QOS)
        self._cmd_pub = bus.publisher(g.command_topic, "std_msgs/msg/String", EVENT_QOS)

        def grid(msg: Any) -> GridView:
            g, res, origin = occupancy_grid_to_numpy(msg)
            st = msg.header.stamp
            return GridView(g, res, origin, int(st.sec) * 10**9 + int(st.nanosec), str(msg.header.frame_id))

        def traj(msg: Any) -> TrajectoryView:
            from mapg_robot.msgs.trajectory import multidof_trajectory_to_arrays

            joint = msg.joint_names[0] if msg.joint_names else "base"
            t_s, poses, _v, _a = multidof_trajectory_to_arrays(msg, joint)
            st = msg.header.stamp
            return TrajectoryView(t_s, poses, float(t_s[-1] - t_s[0]) if len(t_s) else 0.0,
                                  int(st.sec) * 10**9 + int(st.nanosec))

        streams: list[tuple[str, str, str, str, Callable[[Any], Any]]] = [
            ("map", "map", m.map_topic, "nav_msgs/msg/OccupancyGrid", grid),
            ("pose", "pose_xyyaw", m.pose_topic, "geometry_msgs/msg/PoseStamped", lambda s: poses_xyyaw([s.pose])[0]),
            ("goal_density", "goal_density", g.goal_density_topic, "nav_msgs/msg/OccupancyGrid", grid),
            ("goal_pose", "goal_pose_xyyaw", g.goal_pose_topic, "geometry_msgs/msg/PoseStamped",
             lambda s: poses_xyyaw([s.pose])[0]),
            ("goal_candidates", "goal_candidates_xyyaw", g.goal_candidates_topic, "nav_msgs/msg/Path",
             lambda s: poses_xyyaw([p.pose for p in s.poses])),
            ("path", "path_xyyaw", p.path_topic, "nav_msgs/msg/Path", lambda s: poses_xyyaw([p.pose for p in s.poses])),
            ("trajectory", "trajectory", p.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory", traj),
            ("control_state", "control_state", c.state_topic, "std_msgs/msg/String", json_doc),
            ("grounding_result", "grounding_result", g.result_topic, "std_msgs/msg/String", json_doc),
            ("plan_result", "plan_result", p.plan_result_topic, "std_msgs/msg/String", json_doc),
        ]
        self._querier = bus.session.declare_querier(bus.raw_key(g.command_key))
        from mapg_robot.console.link import RobotLink

        self.link = RobotLink(bus, cfg, clock)  # reachability and clock offset, for the commands' age
        self._origin, self._seq = f"console-{bus.zid[:8]}-{time.time_ns() // 1_000_000 % 10**8:x}", 0
        from mapg_robot.bus.presence import declare_presence

        # the control node sees a console that disconnects or dies mid-motion (control_node.console_lost)
        from mapg_robot.console.teleop import TeleopSender

        self.teleop = TeleopSender(bus, cfg)  # intent to the control node (never /cmd_vel itself)
        self._entities: list[Any] = [self._stop_pub, self._cmd_pub, self.teleop, declare_presence(bus, "console")]
        for kind, attr, topic, msgtype, convert in streams:
            qos = LATCHED_QOS if kind == "map" else DEFAULT_QOS  # a fixed map is published once, latched
            self._entities.append(bus.subscribe(topic, msgtype, self._stream(kind, attr, convert), qos))
        self._entities.append(bus.subscribe(m.graph_updates_topic, "std_msgs/msg/String", self._on_graph_delta))
        self._entities.append(bus.subscribe_any(cfg.console.status_pattern, self._on_status))
        from mapg_robot.console.mapsession import SessionWatch

        self._entities.append(SessionWatch(bus, self.reset))

    def close(self) -> None:
        """Undeclare this client's publishers and subscriptions (the bus stays open)."""
        self.link.close()
        for entity in reversed(self._entities):
            entity.close()
        self._entities.clear()
        if not self.bus.closed:
            self._querier.undeclare()

    # -- hooks ---------------------------------------------------------------------------------
    def on(self, kinds: str | tuple[str, ...] | None, hook: Hook) -> None:
        """Call `hook(kind, value)` on every update of `kinds` (None = all). Runs on a bus thread."""
        wanted = None if kinds is None else frozenset((kinds,) if isinstance(kinds, str) else kinds)
        if wanted is not None and not wanted <= set(KINDS):
            raise MapgError(f"unknown console stream(s) {sorted(wanted - set(KINDS))}; known: {', '.join(KINDS)}")
        with self._lock:
            self._hooks.append((wanted, hook))

    def _emit(self, kind: str, value: Any) -> None:
        with self._lock:
            hooks = list(self._hooks)
        for wanted, hook in hooks:
            if wanted is None or kind in wanted:
                try:
                    hook(kind, value)
                except Exception:  # a UI bug must not stop the other hooks
                    log.exception("console hook for %s raised", kind)

    def _stream(self, kind: str, attr: str, convert: Callable[[Any], Any]) -> Callable[[Any, SampleInfo], None]:
        def on_msg(msg: Any, _info: SampleInfo) -> None:
            try:
                value = convert(msg)
            except MapgError as exc:
                log.warning("ignoring a %s message: %s", kind, exc)
                return
            if kind == "map" and (why := frame_change(self.latest.map, value)) is not None:
                self.reset(why)
            setattr(self.latest, attr, value)
            self._emit(kind, value)

        return on_msg

    def reset(self, reason: str) -> None:
        """Forget the map session (a new run, a new map frame) and tell the hooks ("reset", reason)."""
        log.warning("console: %s", reason)
        clear_session(self.latest)
        self._emit("reset", reason)

    # -- commands ------------------------------------------------------------------------------
    def send_command(self, text: str, timeout_s: float | None = None, *, check_link: bool = True) -> dict[str, Any]:
        """Send a command; returns the grounding node's reply (status grounded|clarification|error, ...).

        Asks the grounding node's `command_key` queryable (waiting up to `timeout_s`, default
        `console.command_timeout_s`); when no such queryable exists on the bus the text is
        published on the command topic instead and the reply is `{"status": "sent", ...}` (the
        result then arrives on the result topic). A node that exists but does not answer in time
        gives `{"status": "error", ...}`; the command is never sent twice. Empty text raises MapgError.

        The command carries its age (console/link.py: send time, clock offset, this console's sequence
        number); the node refuses one that arrives too old. When the grounding node does not answer pings
        (an outage) the command is not sent: `{"status": "error", "kind": "not_reachable", "sent": False, ...}`;
        `check_link=False` sends it anyway (the node's age check still applies).
        """
        text = (text or "").strip()
        if not text:
            raise MapgError("the command is empty: type what the robot should do, e.g. 'go to the fridge'")
        return self._send({"text": text}, text, timeout_s, check_link)

    def answer(self, clarification_id: str, option_id: str, timeout_s: float | None = None) -> dict[str, Any]:
        """Answer the question of a clarification reply with one of its options (`option_id`).

        Sends `mapg-clarification-answer/1` the way `send_command` sends text; the node resumes the
        grounding of that command with the choice fixed and replies as to a command (status grounded,
        clarification (the next question) or error with one sentence: expired, superseded, ...)."""
        from mapg_robot.nodes.commands import ANSWER_SCHEMA

        if not clarification_id or not option_id:
            raise MapgError("this question cannot be answered by choosing: type the command again")
        body = {"schema": ANSWER_SCHEMA, "clarification_id": str(clarification_id), "option_id": str(option_id)}
        return self._send(body, f"(answer {option_id} to {clarification_id})", timeout_s, True)

    def _send(self, body: dict[str, Any], shown: str, timeout_s: float | None, check_link: bool) -> dict[str, Any]:
        stamp = self.link.stamp()  # now: the age counts the console's own wait for the link too
        t = self.cfg.grounding_node
        timeout = self.cfg.console.command_timeout_s if timeout_s is None else timeout_s
        if not self._grounding_node_present(min(1.0, timeout)):
            self._cmd_pub.publish(_string(body.get("text") or json.dumps(body)))  # no node: no link to judge
            return {"query": shown, "status": "sent",
                    "message": f"no grounding node serves '{t.command_key}'; the command was published on "
                               f"{t.command_topic} (its result will arrive on {t.result_topic})"}
        if check_link and not self.link.reachable(min(self.cfg.console.link_wait_s, timeout)):
            return {"query": shown, "status": "error", "kind": "not_reachable", "message": NOT_REACHABLE,
                    "error": NOT_REACHABLE, "will_move": False, "sent": False}
        with self._lock:
            self._seq += 1
            body = {**body, "id": f"{self._origin}-{self._seq}", "origin": self._origin, "seq": self._seq, **stamp}
        try:
            reply = self.bus.query_json(t.command_key, json.dumps(body).encode("utf-8"), timeout_s=timeout)
        except MapgError as exc:  # a slow node is not asked twice: the command is not re-sent on the topic
            return {"query": shown, "status": "error", "error": str(exc)}
        if not isinstance(reply, dict):
            return {"query": shown, "status": "error", "error": "the grounding node's reply is not a JSON object"}
        self.latest.grounding_result = reply
        self._emit("grounding_result", reply)
        return reply

    def where(self) -> str:
        """Which bus this console is on, for a person: domain and endpoints."""
        c = self.bus.config
        eps = ", ".join([*(f"listening on {e}" for e in c.listen), *(f"connected to {e}" for e in c.connect_endpoints())])
        return f"domain {c.domain_id}" + (f", {eps}" if eps else "")

    def grounding_present(self, wait_s: float) -> bool:
        """Whether a grounding node answers commands on this bus (waits up to `wait_s`)."""
        return self._grounding_node_present(wait_s)

    def _grounding_node_present(self, wait_s: float) -> bool:
        """True once a `command_key` queryable is known to Zenoh (polled up to `wait_s`)."""
        deadline = time.monotonic() + wait_s
        while not self._querier.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def stop(self, reason: str = "operator") -> None:
        """Publish stop at once (the control node zeroes /cmd_vel); `reason` goes to the log only."""
        log.warning("console stop: %s", reason)
        msgtype = self.cfg.grounding_node.stop_msgtype
        from mapg_robot.msgs.typestore import msg_class

        self._stop_pub.publish(_string(reason) if msgtype.endswith("/String") else msg_class(msgtype)())

    # -- scene graph ---------------------------------------------------------------------------
    def refresh_scene_graph(self, timeout_s: float = 2.0) -> dict[str, Any] | None:
        """Query the whole graph from the mapping node; None (logged) when nobody answers."""
        try:
            doc = self.bus.query_json(self.cfg.mapping_node.graph_key, timeout_s=timeout_s)
        except MapgError as exc:
            log.info("scene graph not available yet: %s", exc)
            return None
        with self._graph_lock:
            self.latest.scene_graph = doc
        self._emit("scene_graph", doc)
        return doc

    def _on_graph_delta(self, msg: Any, _info: SampleInfo) -> None:
        from mapg_robot.nodes.graph_delta import DeltaError, apply_delta

        delta = json_doc(msg)
        with self._graph_lock:
            doc = self.latest.scene_graph or {"metadata": {"version": 0}, "objects": []}
            try:
                doc = apply_delta(doc, delta)
            except (DeltaError, KeyError, TypeError, ValueError) as exc:
                log.info("scene graph delta skipped (%s); querying the whole graph", exc)
                doc = None
            if doc is not None:
                self.latest.scene_graph = doc
        if doc is None:
            threading.Thread(target=self.refresh_scene_graph, daemon=True, name="console-graph").start()
        else:
            self._emit("scene_graph", doc)

    # -- node health ---------------------------------------------------------------------------
    def _on_status(self, key: Any, info: SampleInfo) -> None:
        from mapg_robot.msgs.typestore import deserialize

        if not key.msgtype.endswith("DiagnosticArray"):
            return
        try:
            msg = deserialize(info.cdr, key.msgtype)
        except Exception:  # a foreign sample on the pattern: not ours to judge
            return
        for st in msg.status:
            name = st.name.split("/")[-1] or key.topic
            health = NodeHealth(int(st.level), st.message, {kv.key: kv.value for kv in st.values}, time.time_ns())
            self.latest.statuses[name] = health
            self._emit("status", (name, health))


def _string(text: str) -> Any:
    from mapg_robot.msgs.nav import string_msg

    return string_msg(text)
