"""The live planner node: goal candidates in, a collision-free path and a ruckig trajectory out.

Inputs: `grounding_node.goal_candidates_topic` (nav_msgs/Path: the goals in order; the newest
pre-empts any still waiting), the occupancy grid `mapping_node.map_topic` (or a fixed map folder /
Nav2 YAML, `map_path`), the robot pose `mapping_node.pose_topic`, the base command actually sent
(`robot.base.cmd_vel_topic`, for the start velocity of a plan made while moving), the stop and
cancel topics (drop what waits and what is being planned) and the grounding results (only to
name the command id in the outcome).

For each goal message: a Costmap of the newest grid (rebuilt only when it changed; built while
idle), `motion.planner.Planner.plan(start = latest pose, goals)` falling back down the list,
then `motion.trajectory.time_parameterize(path, start_velocity)`; the start velocity is the last
/cmd_vel (base_link) rotated into `map` when it is younger than the base's command timeout, so
a new command pre-empts a motion smoothly. Publishes `planner_node.path_topic` (nav_msgs/Path),
`trajectory_topic` (MultiDOFJointTrajectory sampled at `trajectory.sample_hz`; header stamp = the
trajectory's t = 0: the start pose's stamp, for a base at rest advanced by the planning time) and the outcome JSON
(`nodes/results.py`, mapg-plan-result/1) on `plan_result_topic`, failures with their reasons.

Replanning (`nodes/replan.py`): a replan request of the control node (`control_node.replan_topic`)
plans the goal the base was driving to again from the newest pose; a new /map that blocks that
goal while the control node follows it (its state on `control_node.state_topic`) replans to the
nearest free pose within `goal_free_search_m`, or cancels and says so. Both results carry
`replan` (why). A stop or cancel forgets the goal.

Stale pose: a plan never starts from a pose older than `max_pose_age_s` (timed per `pose_time`): after
a link outage the newest pose here can be seconds old while the base stands elsewhere. The goal waits
up to `pose_wait_s` for a fresh pose, else it fails with status "stale_pose" and one sentence.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict, deque
from pathlib import Path
from typing import Any

import numpy as np

from drivers.cmd_vel import subscribe_cmd_vel
from mapg_robot.bus.keys import EVENT_QOS
from mapg_robot.errors import MapgError
from mapg_robot.msgs.nav import string_msg
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.nodes.base import ERROR, OK, WARN, Node, NodeStatus
from mapg_robot.nodes.fixed_map import fixed_costmap
from mapg_robot.nodes.goal_msgs import candidates_from_path
from mapg_robot.nodes.inputs import POSE_STAMPED, LatestCdr, LatestPose
from mapg_robot.nodes.replan import DRIVING, ActiveGoal, free_goals_near, goal_blocked
from mapg_robot.nodes.results import plan_result_doc
from mapg_robot.nodes.work import WorkQueue

log = logging.getLogger(__name__)
STRING, OCCUPANCY_GRID, PATH = "std_msgs/msg/String", "nav_msgs/msg/OccupancyGrid", "nav_msgs/msg/Path"
TRAJECTORY = "trajectory_msgs/msg/MultiDOFJointTrajectory"
ERROR_HOLD_S = 10.0


class PlannerNode(Node):
    """See the module docstring. `map_path` = a fixed map instead of the live /map."""

    def __init__(self, cfg, bus=None, map_path: str | Path | None = None):
        pn, gn, mn = cfg.planner_node, cfg.grounding_node, cfg.mapping_node
        self._fixed = fixed_costmap(map_path, cfg.planner) if map_path is not None else None
        super().__init__("planner", bus=bus, bus_config=cfg.bus, status_topic=pn.status_topic, status_hz=pn.status_hz)
        self.cfg, self.pn, self.frame = cfg, pn, cfg.robot.frames.map
        self.goals = WorkQueue(1)  # keep-last: a newer goal pre-empts one still waiting
        self.pose = LatestPose(self.frame)
        self.map_in = LatestCdr()
        self._planner = None
        self._planner_version = -1
        self._epoch = 0  # +1 on every stop / cancel: plans begun before it are dropped
        self._cmd_vel: tuple[np.ndarray, int] | None = None  # (vx, vy, wz base_link, receipt ns)
        self._ids: OrderedDict[int, str] = OrderedDict()  # goal stamp ns -> command id
        self._lock = threading.Lock()
        self._ids_cond = threading.Condition(self._lock)
        self.planned = self.failed = self.dropped_by_stop = self.replanned = 0
        self.active: ActiveGoal | None = None  # the goal the base drives to (nodes/replan.py)
        self.last: dict[str, Any] | None = None
        self.last_error: str | None = None
        self.last_error_s = 0.0
        self.plan_ms: deque[float] = deque(maxlen=1000)
        self.smooth_ms: deque[float] = deque(maxlen=1000)
        self.warm = threading.Event()  # set once the first costmap was warmed up on (nodes/planner_warm.py)
        self.warm_up: dict[str, Any] | None = None

        self.path_pub = self.bus.publisher(pn.path_topic, PATH, EVENT_QOS)
        self.traj_pub = self.bus.publisher(pn.trajectory_topic, TRAJECTORY, EVENT_QOS)
        self.result_pub = self.bus.publisher(pn.plan_result_topic, STRING, EVENT_QOS)
        self.cancel_pub = self.bus.publisher(gn.cancel_topic, STRING, EVENT_QOS)
        sub = self.bus.subscribe_cdr
        self._subs += [
            sub(gn.goal_candidates_topic, PATH, self._on_goals),
            sub(mn.pose_topic, POSE_STAMPED, self.pose),
            sub(gn.stop_topic, gn.stop_msgtype, lambda _c, _i: self._on_stop("stop")),
            sub(gn.cancel_topic, STRING, lambda _c, _i: self._on_stop("cancel")),
            sub(gn.result_topic, STRING, self._on_grounding_result),
            sub(cfg.control_node.replan_topic, STRING, self._on_replan),
            sub(cfg.control_node.state_topic, STRING, self._on_control_state),
            *subscribe_cmd_vel(self.bus, cfg.robot.base.cmd_vel_topic, self._on_cmd_vel),  # Twist or TwistStamped
        ]
        if self._fixed is None:
            self._subs.append(sub(mn.map_topic, OCCUPANCY_GRID, self.map_in))
        else:  # no mapping node runs: the consoles get the fixed map on /map (nodes/fixed_map.py)
            from mapg_robot.nodes.fixed_map import publish_fixed_map

            publish_fixed_map(self, self._fixed, mn.map_topic, cfg.robot.frames.map)
        self.thread(self._work, "worker")

    # ---------------------------------------------------------------- callbacks (light)
    def _on_goals(self, cdr: bytes, info) -> None:
        with self._lock:
            epoch = self._epoch
        self.goals.put((cdr, info.recv_time_ns, epoch, None), len(cdr))

    def _on_cmd_vel(self, cmd, info, _msgtype: str) -> None:
        v = np.array([cmd.vx, cmd.vy, cmd.wz], dtype=np.float64)
        with self._lock:
            self._cmd_vel = (v, info.recv_time_ns)

    def _on_stop(self, kind: str) -> None:
        with self._lock:
            self._epoch += 1
            self.active = None
        while self.goals.get(0.0) is not None:
            self.dropped_by_stop += 1

    def _on_replan(self, cdr: bytes, _info) -> None:
        try:
            reason = str(json.loads(deserialize(cdr, STRING).data)["reason"])
        except Exception:
            reason = "replan requested"
        self._replan(reason)

    def _replan(self, reason: str, goals: list | None = None) -> None:
        """Plan the active goal (or `goals` for it) again from the newest pose, on the worker."""
        from mapg_robot.msgs.typestore import serialize
        from mapg_robot.nodes.goal_msgs import candidates_path_msg

        with self._lock:
            active, epoch = self.active, self._epoch
        if active is None:
            log.info("planner: %s, but no goal is being driven to: nothing replanned", reason)
            return
        cdr = serialize(candidates_path_msg(goals or active.goals, active.goal_stamp_ns, self.frame), PATH)
        self.goals.put((cdr, time.time_ns(), epoch, reason), len(cdr))

    def _on_control_state(self, cdr: bytes, _info) -> None:
        try:
            doc = json.loads(deserialize(cdr, STRING).data)
        except Exception:
            return
        with self._lock:
            if self.active is not None and doc.get("trajectory_stamp_ns") == self.active.trajectory_stamp_ns:
                self.active.driving = doc.get("status") == DRIVING
                if doc.get("status") == "arrived":
                    self.active = None

    def _check_goal(self) -> None:
        """A new grid: is the goal being driven to still free? Else replan nearby or cancel (nodes/replan.py)."""
        with self._lock:
            active = self.active
        if active is None or not active.driving or self._planner is None:
            return
        planner = (self._planner.narrow or self._planner) if active.narrow else self._planner
        if not goal_blocked(planner, active.goal_xyyaw):
            return
        within = self.pn.goal_free_search_m
        pose = self.pose.latest
        start_xy = None if pose is None else pose.xyyaw[:2]
        goals, dist = free_goals_near(planner, active, within, start_xy)
        if not goals and planner is self._planner and planner.narrow is not None:  # the plan may go narrow
            goals, dist = free_goals_near(planner.narrow, active, within, start_xy)
        g = active.goal_xyyaw
        if goals:
            where = f"the nearest free pose {dist:.2f} m away" if dist is not None else "the next candidate"
            self._replan(f"the goal ({g[0]:.2f}, {g[1]:.2f}) became occupied: replanning to {where}", goals)
            return
        with self._lock:
            self.active = None
        msg = (f"the goal ({g[0]:.2f}, {g[1]:.2f}) became occupied and no free pose is within {within:g} m: the "
               "motion is cancelled; give a new command")
        self.cancel_pub.publish(string_msg(f"cancel: {msg}"))
        self.failed += 1
        self._publish(plan_result_doc("failed", msg, command_id=self.command_id(active.goal_stamp_ns, 0.0),
                                      goal_stamp_ns=active.goal_stamp_ns, replan="goal occupied"))

    def _on_grounding_result(self, cdr: bytes, _info) -> None:
        try:
            doc = json.loads(deserialize(cdr, STRING).data)
            stamp, cid = int(doc["stamp_ns"]), str(doc["command_id"])
        except Exception:  # not a result record: nothing to name
            return
        with self._lock:
            self._ids[stamp] = cid
            while len(self._ids) > 256:
                self._ids.popitem(last=False)
            self._ids_cond.notify_all()

    def command_id(self, stamp_ns: int, wait_s: float = 0.2) -> str | None:
        """The command id of a goal stamp, from the grounding results (published just before the goal; their
        callback may run a little after the goal's, so wait up to `wait_s`); None when none came."""
        with self._ids_cond:
            self._ids_cond.wait_for(lambda: stamp_ns in self._ids, wait_s)
            return self._ids.get(stamp_ns)

    # ---------------------------------------------------------------- worker
    def _work(self) -> None:
        while not self.stop_event.is_set():
            got = self.goals.get(timeout_s=0.05)
            t0 = time.perf_counter()
            try:
                if self._refresh_planner():
                    self._check_goal()
            except MapgError as exc:
                self._error(f"the occupancy grid cannot be planned on: {exc}")
            if got is not None:
                self._handle(*got[0], waited_ms=1e3 * (got[1] + time.perf_counter() - t0))  # (cdr, ns, epoch[, why])
            elif self._planner is not None and not self.warm.is_set():  # idle: never ahead of a waiting goal
                from mapg_robot.nodes.planner_warm import warm_up

                self.warm_up = warm_up(self._planner, self.cfg, self.frame)
                self.warm.set()

    def _refresh_planner(self) -> bool:
        """Build the planner on the newest grid; True when a new live grid came."""
        from mapg_robot.motion.planner import Planner

        if self._fixed is not None:
            if self._planner is None:
                self._planner = Planner(self._fixed, self.cfg.planner, self.cfg.robot.base)
            return False
        cdr, version = self.map_in.get()
        if cdr is None or version == self._planner_version:
            return False
        self._planner = Planner.for_msg(deserialize(cdr, OCCUPANCY_GRID), self.cfg.planner, self.cfg.robot.base)
        self._planner_version = version
        return True

    @property
    def has_map(self) -> bool:
        """A costmap to plan on is in hand."""
        return self._planner is not None

    def start_velocity(self, yaw: float, now_ns: int | None = None) -> np.ndarray:
        """(3,) vx, vy, wz in `map` of the last /cmd_vel at heading `yaw`; zero when older than the base timeout."""
        from drivers.base import BaseCommand
        from mapg_robot.motion.follower import base_velocity_in_map

        with self._lock:
            cv = self._cmd_vel
        now = time.time_ns() if now_ns is None else now_ns
        if cv is None or (now - cv[1]) * 1e-9 > self.cfg.robot.base.cmd_timeout_s:
            return np.zeros(3)
        return base_velocity_in_map(BaseCommand(*map(float, cv[0])), yaw)

    def _handle(self, cdr: bytes, recv_ns: int, epoch: int, replan: str | None = None, waited_ms: float = 0.0) -> None:
        from mapg_robot.motion.narrow import drive_settings
        from mapg_robot.motion.planner import PlanningError
        from mapg_robot.motion.trajectory import TrajectoryError, time_parameterize

        t0 = time.perf_counter()
        try:
            goals, stamp = candidates_from_path(deserialize(cdr, PATH), self.frame)
        except Exception as exc:
            self._error(f"a goal-candidates message was rejected: {exc}")
            return
        out = dict(command_id=self.command_id(stamp, 0.0), goal_stamp_ns=stamp, waited_ms=waited_ms, replan=replan,
                   received_ns=recv_ns)
        pose, stale_s = self._fresh_pose(epoch)
        if stale_s is not None:
            return self._fail("stale_pose", f"the robot's pose is {stale_s:.1f} s old (the limit is "
                              f"{self.pn.max_pose_age_s:g} s) and no newer one came within {self.pn.pose_wait_s:g} s: "
                              "nothing planned; the link to the robot may be down", {**out, "pose_age_s": stale_s})
        if self._planner is None:
            return self._fail("no_map", f"no occupancy grid on {self.cfg.mapping_node.map_topic} yet: nothing "
                              "planned", out)
        if pose is None:
            return self._fail("no_pose", f"no robot pose on {self.cfg.mapping_node.pose_topic} yet: nothing "
                              "planned", out)
        start = np.array(pose.xyyaw)
        v0 = self.start_velocity(start[2])
        out.update(start_xyyaw=start, start_velocity=v0, pose_age_s=(time.time_ns() - pose.recv_ns) * 1e-9)
        a = self.active  # a replan of a goal planned narrow starts at the narrow margin
        narrow_first = replan is not None and a is not None and a.narrow and a.goal_stamp_ns == stamp
        try:
            plan = self._planner.plan(start, goals, narrow_first=narrow_first)
        except PlanningError as exc:
            return self._fail("failed", str(exc), {**out, "tried": exc.tried, "plan_ms": 1e3 * (time.perf_counter() - t0)})
        t1 = time.perf_counter()
        try:
            # checked against the grid it was planned on: the smoothed corners keep the footprint and
            # the safety margin clear (costmap.trajectory_clearance_m)
            # a base that already stands closer (the start escape) may leave, but never get closer than it is
            # (a narrow passage: smaller deviation budget and clearance, slower; motion/narrow.py)
            drive = drive_settings(plan.narrow, self.cfg.robot.base, self.cfg.planner, self.cfg.trajectory)
            at_start = float(self._planner.costmap.clearance(start[None, :2])[0])
            traj = time_parameterize(plan.path_xyyaw, drive.base, drive.trajectory, start_velocity=v0,
                                     costmap=self._planner.costmap,
                                     min_clearance_m=min(drive.min_clearance_m, at_start - 0.01))
        except TrajectoryError as exc:
            return self._fail("failed", f"the planned path cannot be time-parameterised: {exc}", {**out, "plan": plan})
        t2 = time.perf_counter()
        with self._lock:
            stale = epoch != self._epoch
        if stale:  # a stop came while planning: nothing goes out
            self.dropped_by_stop += 1
            if out["command_id"] is None:
                out["command_id"] = self.command_id(stamp)
            self._publish(plan_result_doc("cancelled", "a stop or cancel arrived while planning; nothing sent",
                                          plan=plan, plan_ms=1e3 * (t1 - t0), smooth_ms=1e3 * (t2 - t1), **out))
            return
        from mapg_robot.nodes.trajectory_cdr import trajectory_cdr  # trajectory_msgs_of's messages, serialised

        # t = 0 is the start pose's stamp; a base at rest is still standing there however long the planning
        # took (seconds for a hard goal on a loaded box), so its trajectory starts now, in that pose's clock
        t0_ns = pose.stamp_ns if any(abs(v) > 1e-3 for v in v0) else pose.stamp_ns + time.time_ns() - pose.recv_ns
        path_cdr, traj_cdr = trajectory_cdr(traj, self.cfg.trajectory.sample_hz, t0_ns, self.frame)
        with self._lock:
            self.active = ActiveGoal(goals, stamp, plan.goal_index, tuple(map(float, plan.goal_xyyaw)), t0_ns,
                                     narrow=plan.narrow)
        self.traj_pub.publish_cdr(traj_cdr)  # first: the control node starts on it (the result's naming can wait)
        total = 1e-6 * (time.time_ns() - recv_ns)  # candidates received -> trajectory published
        t3 = time.perf_counter()
        self.path_pub.publish_cdr(path_cdr)
        self.replanned += replan is not None
        if out["command_id"] is None:
            out["command_id"] = self.command_id(stamp)
        self.planned += 1
        self.plan_ms.append(1e3 * (t1 - t0))
        self.smooth_ms.append(1e3 * (t2 - t1))
        g = plan.goal_xyyaw
        msg = (f"{plan.status}: {plan.length_m:.2f} m to goal {plan.goal_index} ({g[0]:.2f}, {g[1]:.2f}) in "
               f"{traj.duration:.1f} s") if replan is None else f"replanned ({replan}): {plan.length_m:.2f} m to " \
            f"({g[0]:.2f}, {g[1]:.2f}) in {traj.duration:.1f} s"
        if plan.narrow:
            msg += f" through a narrow passage (footprint + {self.cfg.planner.narrow_inflation_m:.2f} m, slower)"
        doc = plan_result_doc(plan.status, msg, plan=plan, trajectory=traj, trajectory_stamp_ns=t0_ns,
                              plan_ms=1e3 * (t1 - t0), smooth_ms=1e3 * (t2 - t1), total_ms=total, **out)
        doc["publish_ms"] = round(1e3 * (t3 - t2), 3)  # messages built and the trajectory put on the bus
        self._publish(doc)

    def pose_age_s(self, pose, now_ns: int | None = None) -> float | None:
        """Seconds since `pose` (planner_node.pose_time), None when not judged ('auto' with a replay's stamps)."""
        now = time.time_ns() if now_ns is None else now_ns
        mode = self.pn.pose_time
        if mode == "receipt":
            return (now - pose.recv_ns) * 1e-9
        if mode == "auto" and abs(pose.recv_ns - pose.stamp_ns) * 1e-9 > self.cfg.control_node.clock_tolerance_s:
            return None
        return (now - pose.stamp_ns) * 1e-9

    def _fresh_pose(self, epoch: int):
        """(the newest pose, None), waiting up to pose_wait_s for one younger than max_pose_age_s; (pose, its
        age s) when none came (or a stop came meanwhile: then the caller's epoch check drops the plan)."""
        pose, limit = self.pose.latest, self.pn.max_pose_age_s
        if pose is None or limit is None:
            return pose, None
        deadline = time.monotonic() + self.pn.pose_wait_s
        while (age := self.pose_age_s(pose)) is not None and age > limit:
            with self._lock:
                stopped = epoch != self._epoch
            if stopped or time.monotonic() >= deadline or self.stop_event.wait(0.01):
                return pose, age
            pose = self.pose.latest
        return pose, None

    def _fail(self, status: str, message: str, fields: dict[str, Any]) -> None:
        self.failed += 1
        if fields.get("command_id") is None:
            fields["command_id"] = self.command_id(fields["goal_stamp_ns"])
        if self.pn.cancel_on_failure:
            self.cancel_pub.publish(string_msg(f"cancel: the goal of command {fields.get('command_id')} cannot be "
                                               f"planned ({status})"))
            message += "; any motion in progress is cancelled"
        self._publish(plan_result_doc(status, message, **fields))

    def _publish(self, doc: dict[str, Any]) -> None:
        with self._lock:
            self.last = doc
        try:
            self.result_pub.publish(string_msg(json.dumps(doc, separators=(",", ":"))))
        except MapgError as exc:  # the bus is closing
            log.debug("plan result not published: %s", exc)

    def _error(self, message: str) -> None:
        self.last_error, self.last_error_s = message, time.monotonic()

    # ---------------------------------------------------------------- status
    def status(self) -> NodeStatus:
        last = self.last or {}
        from mapg_robot.bench.stats import percentile

        pct = (lambda a, q: percentile(a, q, 1))
        values = {"planned": self.planned, "failed": self.failed, "dropped_by_stop": self.dropped_by_stop,
                  "replanned": self.replanned,
                  "map": "fixed" if self._fixed is not None else ("yes" if self._planner is not None else "no"),
                  "poses": self.pose.received, "last_status": last.get("status", ""),
                  "last_plan_ms": last.get("plan_ms"), "last_smooth_ms": last.get("smooth_ms"),
                  "plan_p50_ms": pct(self.plan_ms, 50), "plan_p95_ms": pct(self.plan_ms, 95),
                  "smooth_p95_ms": pct(self.smooth_ms, 95)}
        if self.failure:
            return NodeStatus(ERROR, self.failure, values)
        if self.last_error is not None and time.monotonic() - self.last_error_s < ERROR_HOLD_S:
            return NodeStatus(ERROR, self.last_error, values)
        if self._planner is None:
            return NodeStatus(WARN, f"waiting for the occupancy grid on {self.cfg.mapping_node.map_topic}", values)
        if last.get("status") in ("failed", "no_pose", "stale_pose"):
            return NodeStatus(WARN, last.get("message", ""), values)
        return NodeStatus(OK, "ready" if not last else last.get("message", "ready"), values)
