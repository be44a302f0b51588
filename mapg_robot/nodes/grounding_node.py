"""The live grounding node: operator commands in, MAPG goals out (`grounding_node` config section).

Inputs: commands as std_msgs/String on `command_topic` and on the Zenoh queryable `command_key`
(payload = the text; the reply is the result JSON); the scene graph of the mapping node (query
`mapping_node.graph_key` once, then the deltas on `mapping_node.graph_updates_topic`) and its
occupancy grid (`mapping_node.map_topic`) as free space, or a fixed map (`map_path`: a map
folder, scene-graph or simulator GT JSON, as `mapg ground --map`); the robot pose
(`mapping_node.pose_topic`, for "to my left" and the nav pose's approach side). The live graph and
its free space are kept current on the worker by nodes/grounding_map.py.

Outputs: the result of every command (`nodes/results.py`, mapg-grounding-result/1) on
`result_topic`; for a grounded motion command the goal density (OccupancyGrid 0..100), the goal
pose and the goal candidates (nav pose, then the top-k waypoints) the planner plans to, all
stamped with the command's receipt time. Questions ("where is ...?") get their answer and
density but move nothing (unless `drive_on_questions`). While the base drives, a fuller live map
that lets the nav pose stand nearer the goal point sends the candidates again (nodes/goal_refine.py).

Clarifications: a command that ends in a question with options keeps it open (nodes/clarify.py,
`clarification_timeout_s`) with its parsed clauses; the result carries its `clarification_id` and
each option's `option_id`. A `mapg-clarification-answer/1` payload on the same topic / queryable
resumes that grounding with the chosen anchor pinned (or the chosen frame set), without parsing
again ("get as close as you can": any reachable pose; "no, never mind": status "declined"); the
result is a normal one (`answer_to` says what it answers). Text that only replies ("yes", "2", an
option's words) answers the waiting question the same way (nodes/clarify.typed_reply). A new
command or a stop supersedes the question; a late, unknown or repeated answer, or an option not
offered, is an error result with one sentence (kind "bad_answer") that moves nothing.

Age: a command stamped by its console (nodes/commands.Stamp) that arrives older than
`max_command_age_s`, or repeated, is refused with one sentence (kind "stale_command"; nodes/command_age.py);
a ping payload (mapg-ping/1) is answered at once with this node's clock (console/link.py).

Stop: a command that is only "stop" / "halt" (or "cancel", see nodes/commands.py) is recognised
in the Zenoh callback, before anything queued, and published at once on `stop_topic` (or
`cancel_topic`); commands still waiting are dropped. A motion command that ends in a question or
an error cancels the motion it was meant to replace (`cancel_on_failure`). No map yet, an
unparseable command, an unknown object: a result with status error / clarification and one
sentence, never a guess. All grounding runs on one worker thread, in arrival order.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

from mapg_robot.bus.keys import EVENT_QOS, GRAPH_DELTA_QOS, LATCHED_QOS
from mapg_robot.errors import MapgError
from mapg_robot.grounding.ledger import Ledger, jsonable
from mapg_robot.msgs.nav import string_msg
from mapg_robot.msgs.typestore import deserialize, msg_class
from mapg_robot.nodes.base import Node, NodeStatus
from mapg_robot.nodes.clarify import Clarifications, declined_doc, pinned_grounder, typed_reply
from mapg_robot.nodes.command_age import CommandAge, is_ping, pong
from mapg_robot.nodes.commands import CANCEL, Answer, Command, CommandIds, is_question, parse_command, stop_kind
from mapg_robot.nodes.goal_msgs import candidates_path_msg, density_grid_msg, goal_candidates, goal_pose_msg
from mapg_robot.nodes.inputs import POSE_STAMPED, LatestCdr, LatestPose
from mapg_robot.nodes.goal_refine import Approach, approach_of, refine_step, subscribe_endings
from mapg_robot.nodes.grounding_map import refresh_freespace, sync_graph
from mapg_robot.nodes.live_map import LiveGraph
from mapg_robot.nodes.results import grounded_message, grounding_result_doc, with_option_ids
from mapg_robot.nodes.work import WorkQueue

log = logging.getLogger(__name__)
STRING, OCCUPANCY_GRID = "std_msgs/msg/String", "nav_msgs/msg/OccupancyGrid"


class GroundingNode(Node):
    """See the module docstring. `map_path` = a fixed map instead of the mapping node's."""

    def __init__(self, cfg, bus=None, map_path: str | Path | None = None, grounder=None):
        from mapg_robot.config.grounding import GroundingConfig
        from mapg_robot.grounding.pipeline import Grounder

        gn, mn = cfg.grounding_node, cfg.mapping_node
        self.gcfg = GroundingConfig.from_app(cfg)
        self.source = None
        if map_path is not None:  # before the bus opens: a bad map leaves nothing behind
            from mapg_robot.grounding.sources import load_source

            self.source = load_source(map_path, self.gcfg)
        self.grounder = grounder or Grounder(self.gcfg)
        super().__init__("grounding", bus=bus, bus_config=cfg.bus, status_topic=gn.status_topic,
                         status_hz=gn.status_hz)
        self.cfg, self.gn, self.frame = cfg, gn, cfg.robot.frames.map
        self.ids = CommandIds()
        self.age = CommandAge(gn.max_command_age_s)  # a command held up by an outage is refused
        self.questions = Clarifications(self.ids.prefix, gn.clarification_timeout_s)
        self.commands = WorkQueue(gn.queue_max_commands)
        self.live = LiveGraph()
        self._deltas: deque[bytes] = deque(maxlen=10_000)
        self._need_query = self.source is None
        self._next_query_s = 0.0
        self._fs = self.source.freespace if self.source is not None else None
        self._fs_key: tuple[int, int] | None = None  # (graph version, map version) the free space was built from
        self.pose = LatestPose(self.frame)
        self.map_in = LatestCdr()
        self._lock = threading.Lock()
        self.handled = self.grounded = self.stops = self.errors = self.refined = 0
        self.approach: Approach | None = None  # the motion whose nav pose a fuller map may refine (goal_refine.py)
        self._approach_key: tuple[int, int] | None = None  # the free-space build it was last checked on
        self._epoch = 0  # +1 on every stop / cancel: a command grounded across one publishes no goal
        self.last: dict[str, Any] | None = None  # the newest result record
        self.last_error: str | None = None
        self.last_error_s = 0.0
        self.latencies_ms: deque[float] = deque(maxlen=1000)
        self.warm = threading.Event()  # set once a command was grounded on the first map (unpublished)

        self.result_pub = self.bus.publisher(gn.result_topic, STRING, EVENT_QOS)
        self.density_pub = self.bus.publisher(gn.goal_density_topic, OCCUPANCY_GRID)
        self.goal_pub = self.bus.publisher(gn.goal_pose_topic, POSE_STAMPED)
        self.candidates_pub = self.bus.publisher(gn.goal_candidates_topic, "nav_msgs/msg/Path")
        self.stop_pub = self.bus.publisher(gn.stop_topic, gn.stop_msgtype, EVENT_QOS)
        self.cancel_pub = self.bus.publisher(gn.cancel_topic, STRING, EVENT_QOS)
        self._subs.append(self.bus.subscribe_cdr(gn.command_topic, STRING, self._on_command_topic))
        self._subs.append(self.bus.subscribe_cdr(mn.pose_topic, POSE_STAMPED, self.pose))
        self._subs.extend(subscribe_endings(self))  # stops, cancels and arrivals end a refinement
        if self.source is None:
            # latched map and cached deltas: both fetched from the mapping node on join
            self._subs.append(self.bus.subscribe_cdr(mn.map_topic, OCCUPANCY_GRID, self.map_in, LATCHED_QOS))
            self._subs.append(self.bus.subscribe_cdr(mn.graph_updates_topic, STRING,
                                                     lambda cdr, _info: self._deltas.append(cdr), GRAPH_DELTA_QOS))
        else:  # `mapg run --map`: no mapping node; the consoles query the fixed graph (nodes/fixed_map.py)
            from mapg_robot.nodes.fixed_map import serve_fixed_graph

            serve_fixed_graph(self, self.source.graph, mn.graph_key)
        try:  # replies are sent later from the worker: the Zenoh thread only enqueues the query
            self._queryable = self.bus.session.declare_queryable(self.bus.raw_key(gn.command_key), self._on_query)
        except Exception as exc:
            if self._owns_bus:
                self.bus.close()
            raise MapgError(f"could not declare the command queryable '{gn.command_key}': {exc}") from exc
        self.thread(self._work, "worker")

    # ---------------------------------------------------------------- Zenoh callbacks (light)
    def _on_command_topic(self, cdr: bytes, info) -> None:
        try:
            text = deserialize(cdr, STRING).data
        except Exception:
            self._error("a message on the command topic does not decode as std_msgs/String")
            return
        self._receive(text, "topic", info.recv_time_ns, None)

    def _on_query(self, query) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else None
        if is_ping(payload):  # a console's link check and clock offset (console/link.py): answered here
            try:
                query.reply(str(query.key_expr), pong("grounding", self.age.max_age_s), encoding="application/json")
            finally:
                query.drop()
            return
        self._receive(payload, "query", time.time_ns(), query)

    def _receive(self, payload, source: str, recv_ns: int, query) -> None:
        try:
            cmd = parse_command(payload, self.ids, source, recv_ns)
        except MapgError as exc:
            cmd = Command(payload.decode("utf-8", "replace") if isinstance(payload, bytes) else str(payload or ""),
                          self.ids.next(), recv_ns, source)
            self._finish(cmd, grounding_result_doc(cmd, "error", str(exc), kind="bad_command"), query)
            return
        kind = None if isinstance(cmd, Answer) else stop_kind(cmd.text)
        if kind is not None:  # a stop is never too old
            self._stop(cmd, kind, query)
            return
        rec = cmd.as_command("(an answer to a question)") if isinstance(cmd, Answer) else cmd
        why = self.age.refusal(rec, recv_ns)  # held up by an outage, or replayed: refused, nothing moves
        if why is not None:
            doc = grounding_result_doc(rec, "error", why, kind="stale_command")
            doc["age_s"] = round(self.age.age_s(rec, recv_ns), 3)
            self._finish(rec, doc, query)
            return
        self.commands.put((cmd, query), key=source)  # answers too, in arrival order: one queued before supersedes

    def _stop(self, cmd: Command, kind: str, query) -> None:
        """Stop / cancel at once (this thread), drop the commands still waiting, then say so."""
        with self._lock:  # a goal being grounded now is not published after this (see _work)
            self._epoch += 1
            self.approach = None
        self.questions.supersede(cmd)
        if kind == CANCEL:
            self.cancel_pub.publish(string_msg(f"cancel: operator command '{cmd.text}'"))
        else:
            self.stop_pub.publish(msg_class(self.gn.stop_msgtype)(**({"data": cmd.text}
                                                                    if self.gn.stop_msgtype.endswith("String") else {})))
        dropped = []
        while (got := self.commands.get(0.0)) is not None:
            dropped.append(got[0])
        self.stops += 1
        what = "stopping" if kind != CANCEL else "cancelling the motion"
        doc = grounding_result_doc(cmd, "stopped", f"{what} now" + (f"; {len(dropped)} waiting commands dropped"
                                                                     if dropped else ""), kind=kind)
        for old, q in dropped:
            self._finish(old, grounding_result_doc(old, "error", f"dropped: '{cmd.text}' came after it", kind="busy"), q)
        self._finish(cmd, doc, query)

    # ---------------------------------------------------------------- worker
    def _work(self) -> None:
        self.grounder.warm_up()
        while not self.stop_event.is_set():
            sync_graph(self)
            if not self.warm.is_set() and self._graph() is not None and self._fs is not None:
                self._warm_up()
                self.warm.set()
            got = self.commands.get(timeout_s=0.05)
            try:
                refresh_freespace(self)
            except MapgError as exc:
                self._error(f"the live map cannot be used for grounding: {exc}")
            if got is None:  # a command waiting goes first
                try:
                    refine_step(self)
                except Exception as exc:  # a refinement is optional: the motion goes on as sent
                    self._error(f"the nav pose could not be refined: {exc}")
            if got is None:
                continue
            item, query = got[0]
            with self._lock:
                epoch = self._epoch
            t0, waited_ms = time.perf_counter(), 1e-6 * (time.time_ns() - got[0][0].recv_ns)
            if not isinstance(item, Answer):  # "yes", "no", "2" while a question waits: an answer
                item = typed_reply(self.questions.open, item) or item
            if isinstance(item, Answer):
                cmd, doc, goal = self._answer(item, got[0][0])
            elif isinstance(item, dict):  # a bare yes / no to a choice: said so, the question stays open
                cmd, doc, goal = got[0][0], item, None
            else:
                cmd = item
                self.questions.supersede(cmd)
                doc, goal = self._ground(cmd)
            doc["elapsed_ms"] = round(1e3 * (time.perf_counter() - t0), 3)
            doc["waited_ms"] = round(waited_ms, 3)  # receipt -> grounding began (the queue, the map's refresh)
            with self._lock:
                stopped = epoch != self._epoch
            if stopped and goal is not None and doc["will_move"]:  # a stop came while grounding: it wins
                goal = (goal[0], [])
                doc.update(will_move=False, candidates=[], message=doc["message"] + "; not sent: a stop came first")
            self._finish(cmd, doc, query)
            self.approach = None  # new operator input: the old motion's refinement ends
            if goal is not None:  # after the result: the planner finds the command id by the stamp
                with self._lock:  # no stop between the check and the goal going out
                    if epoch != self._epoch:
                        goal = (goal[0], [])
                    self._publish_goal(cmd, *goal)
                    self.approach = approach_of(goal[0], goal[1], cmd.recv_ns, epoch, time.monotonic(),
                                                self.gn.refine_window_s)
                    self._approach_key = self._fs_key

    def _warm_up(self) -> None:
        """Ground one command on the first map, unpublished, so lazy loading is not the operator's wait."""
        graph = self._graph()
        label = next((o.label for o in graph.objects.values()), None)
        if label is not None:
            try:
                self.grounder.ground(f"go to the {label}", graph, self._fs, None)
            except MapgError as exc:
                log.debug("warm-up grounding failed: %s", exc)

    @property
    def graph_version(self) -> int | None:
        """Version of the live graph in use (None with a fixed map, -1 before the first)."""
        return None if self.source is not None else self.live.version

    @property
    def ready(self) -> bool:
        """A graph and free space built from it are in hand (commands can be grounded)."""
        if self.source is not None:
            return True
        return self._fs is not None and self._fs_key is not None and self._fs_key[0] == self.live.version

    def _graph(self):
        return self.source.graph if self.source is not None else self.live.graph

    def _answer(self, ans: Answer, typed: Any = None) -> tuple[Command, dict[str, Any], tuple | None]:
        """Resume the grounding of the question `ans` answers with its choice fixed (no parsing again)."""
        old = self.questions.find(ans.clarification_id)
        cmd = ans.as_command(old.command.text if old is not None else "")
        to = {"clarification_id": ans.clarification_id, "option_id": ans.option_id,
              "command_id": old.command.id if old is not None else None, "reason": None,
              **({"reply": typed.text} if isinstance(typed, Command) else {})}
        try:
            p, opt = self.questions.take(ans)
            parsed, pins, how = p.resume(opt)
        except MapgError as exc:
            to["reason"] = getattr(exc, "reason", "bad_option")
            return cmd, grounding_result_doc(cmd, "error", str(exc), kind="bad_answer", answer_to=to), None
        if how == "decline":
            return cmd, declined_doc(cmd, opt, to), None
        doc, goal = self._ground(cmd, parsed, pins, closest=how == "closest", drive=how in ("closest", "drive"))
        doc["answer_to"] = to
        return cmd, doc, goal

    def _ground(self, cmd: Command, parsed=None, pins: dict[str, str] | None = None, closest: bool = False,
                drive: bool = False) -> tuple[dict[str, Any], tuple | None]:
        """(the result record, (GroundingResult, candidates) to publish or None). `parsed` + `pins`:
        resume an answered question (its Orchestrator result; referent key -> the node chosen);
        `closest`: "get as close as you can"; `drive`: an answer that asks to drive, not a question."""
        graph, fs = self._graph(), self._fs
        pose = self.pose.latest
        robot = pose.xyyaw if pose is not None else None
        version = None if self.source is not None else self.live.version
        common = {"robot_pose": robot, "graph_version": version, "ledger": self.gn.result_ledger}
        if graph is None or fs is None:
            what = (f"the scene graph of the mapping node ({self.cfg.mapping_node.graph_key})" if graph is None
                    else f"an occupancy grid on {self.cfg.mapping_node.map_topic}")
            doc = grounding_result_doc(cmd, "error", f"no map yet: waiting for {what}; nothing will move",
                                       kind="no_map", **common)
            self._cancel_if_moving(cmd, doc)
            return doc, None
        try:
            ledger = Ledger(cmd.text)
            if parsed is None:
                with ledger.stage("parse"):
                    parsed = self.grounder.orchestrator.parse_detailed(cmd.text)
            grounder = pinned_grounder(self.grounder, parsed, pins, graph) if pins else self.grounder
            res = grounder.ground_parsed(parsed, graph, fs, robot, ledger, closest=closest,
                                         question=False if drive else None)
        except MapgError as exc:
            doc = grounding_result_doc(cmd, "error", str(exc), kind="bad_command", **common)
            self._cancel_if_moving(cmd, doc)
            return doc, None
        parse = res.ledger.sections.get("parse") or {}
        question = not drive and is_question(cmd.text, res.type, parse.get("verb"))
        if res.status != "grounded":
            asked = None
            if res.options:  # a question the operator can answer by choosing
                subject = str((res.ledger.sections.get("decision") or {}).get("subject") or "")
                asked = self.questions.ask(cmd, parsed, pins or {}, subject, res.clarification_kind or "",
                                           with_option_ids(jsonable(res.options)), version)
            doc = grounding_result_doc(cmd, "clarification", res.clarification or "I need more detail", res,
                                       clarification=asked, **common)
            if not question:
                self._cancel_if_moving(cmd, doc)
            return doc, None
        move = (not question or self.gn.drive_on_questions) and (res.nav_pose is not None or (
            bool(res.waypoints) and res.nav_reason is None))  # a place with no reachable pose is not driven to
        cands = goal_candidates(res, self.cfg.planner.max_goals, robot) if move else []
        doc = grounding_result_doc(cmd, "grounded", grounded_message(res, move), res, will_move=move,
                                   candidates=cands, **common)
        self.grounded += 1
        return doc, (res, cands)

    def _publish_goal(self, cmd: Command, res, cands: list) -> None:
        t = cmd.recv_ns
        if res.density is not None:
            self.density_pub.publish(density_grid_msg(res.density, t, self.frame))
        if res.nav_pose is not None:
            self.goal_pub.publish(goal_pose_msg(res.nav_pose, t, self.frame))
        if cands:  # last: the planner starts on this one
            self.candidates_pub.publish(candidates_path_msg(cands, t, self.frame))

    def _cancel_if_moving(self, cmd: Command, doc: dict[str, Any]) -> None:
        if self.gn.cancel_on_failure:
            self.cancel_pub.publish(string_msg(f"cancel: command {cmd.id} ('{cmd.text}') was not grounded"))
            doc["message"] += "; any motion in progress is cancelled"

    def _finish(self, cmd: Command, doc: dict[str, Any], query) -> None:
        """Publish the result record, answer the query (if any), count."""
        text = json.dumps(doc, ensure_ascii=False, separators=(",", ":"))
        with self._lock:
            self.handled += 1
            self.last = doc
            if doc["status"] == "error":
                self.errors += 1
            self.latencies_ms.append(1e-6 * (time.time_ns() - cmd.recv_ns))
        try:
            self.result_pub.publish(string_msg(text))
        except MapgError as exc:  # the bus is closing
            log.debug("result of %s not published: %s", cmd.id, exc)
        if query is not None:
            try:
                query.reply(str(query.key_expr), text, encoding="application/json")
            except Exception as exc:  # the caller gave up (timeout) or the session closed
                log.debug("reply to %s not sent: %s", cmd.id, exc)
            finally:
                query.drop()

    def _error(self, message: str) -> None:
        self.last_error, self.last_error_s = message, time.monotonic()

    # ---------------------------------------------------------------- life cycle, status
    def close(self, join_timeout_s: float = 5.0) -> None:
        if not self._closed:
            self.stop()
            try:
                self._queryable.undeclare()
            except Exception as exc:  # the session is already gone
                log.debug("command queryable not undeclared: %s", exc)
        super().close(join_timeout_s)

    def status(self) -> NodeStatus:
        from mapg_robot.nodes.grounding_status import grounding_status

        return grounding_status(self)
