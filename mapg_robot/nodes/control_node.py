"""The live control node: the trajectory follower at `control.rate_hz`, Twist to the base.

Inputs: `planner_node.trajectory_topic` (MultiDOFJointTrajectory in `map`; a new one pre-empts
the current one at once, its t = 0 at its header stamp, 0 = on receipt), the pose (the newer of
`mapping_node.pose_topic` and /odom composed with the newest map -> odom on /tf: nodes/odom_pose.py,
`odom_tf_max_age_s`), `grounding_node.stop_topic` (any message) and `cancel_topic`.
Every tick `motion.follower.Follower.step` turns the latest pose into a base_link command and
the base driver (`control_node.driver`, drivers/registry.py; Twist on
`robot.base.cmd_vel_topic`) sends it, clamped, returning what was actually sent.

Zero velocity: at once from the subscriber callback on stop / cancel (not on the next tick); when
the pose is older than `control.stale_after_s`; when the error exceeds the follower's limits; when
the loop misses its deadline for long (a tick later than `control_node.deadline_s` is counted,
reported and re-timed; a gap beyond `deadline_hard_s` or `deadline_misses` late ticks in a row
cancel: nodes/control_policy.py has the safety argument); when the pose jumps (a large map->odom
correction, `pose_jump_m` / `pose_jump_deg`), then a replan is asked on `replan_topic` (also
when localisation comes back within `stale_replan_s` of the newest pose before it went stale, i.e.
of when the silence began, not of when the follower noticed it; at most `max_replans` in a row); when a console
disconnects or dies while driving (`console_lost: stop`); at once when a peer of
`control_node.watch_nodes` goes away while a trajectory runs (its presence token, bus/presence.py, is gone: process killed, worker died;
trajectories are then refused until it is back; an idle base gets no Twist for it, so teleop
keeps the topic); on `close()` (the driver sends zero). If this node itself dies, the
base's own `robot.base.cmd_timeout_s` stops it. After a halt `zero_repeats` zero
Twists go out, then the node is quiet until the next trajectory. Teleop (consoles' intent on
`control_node.teleop_topic`, executed through the same driver chain when idle): nodes/teleop.py.

Clocks: the follower runs on the wall clock (s). Pose ages use the header stamps when they are
within `clock_tolerance_s` of it (a live robot), else the receipt times (a replayed log);
`pose_time` forces either. Trajectory stamps are mapped the same way as the pose stamps.

Publishes `state_topic` (std_msgs/String JSON, mapg-control-state/1: status, reason, trajectory
stamp, progress, tracking errors, command sent, pose age, teleop) at `state_hz` and on every change.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from typing import Any

from mapg_robot.bus.keys import EVENT_QOS
from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import ns_from_stamp
from mapg_robot.msgs.nav import string_msg
from mapg_robot.msgs.typestore import deserialize
from mapg_robot.nodes.base import ERROR, OK, WARN, Node, NodeStatus
from mapg_robot.nodes.control_policy import CANCEL, LATE, DeadlinePolicy, LocalisationWatch, replan_request
from mapg_robot.nodes.inputs import POSE_STAMPED, pose_time_s
from mapg_robot.nodes.odom_pose import ODOMETRY, TF_MESSAGE, ControlPose, OdomMapPose
from mapg_robot.nodes.teleop import TWIST, Teleop
from mapg_robot.nodes.work import WorkQueue

log = logging.getLogger(__name__)
STRING, TRAJECTORY = "std_msgs/msg/String", "trajectory_msgs/msg/MultiDOFJointTrajectory"
STATE_SCHEMA = "mapg-control-state/1"
JOINT = "base"


def make_driver(cfg, bus):
    """The base driver of `control_node.driver` from the registry (Twist on robot.base.cmd_vel_topic),
    behind the collision monitor when `collision_monitor.enabled` (drivers/monitored_base.py)."""
    from drivers import registry
    from drivers.monitored_base import monitored

    spec: dict[str, Any] = {"type": cfg.control_node.driver}
    if cfg.control_node.driver == "zenoh_base":
        spec["topic"] = cfg.robot.base.cmd_vel_topic
    return monitored(registry.make(spec, bus=bus, base=cfg.robot.base), cfg.collision_monitor, cfg.robot, bus)


class ControlNode(Node):
    """See the module docstring. `driver` = any BaseDriver (default: from the registry, on this bus)."""

    def __init__(self, cfg, bus=None, driver=None):
        from mapg_robot.motion.follower import Follower

        cn, gn = cfg.control_node, cfg.grounding_node
        super().__init__("control", bus=bus, bus_config=cfg.bus, status_topic=cn.status_topic, status_hz=cn.status_hz)
        self.cfg, self.cn, self.frame = cfg, cn, cfg.robot.frames.map
        try:
            self.driver = driver if driver is not None else make_driver(cfg, self.bus)
        except MapgError:
            if self._owns_bus:
                self.bus.close()
            raise
        self.follower = Follower(None, cfg.control, cfg.robot.base)
        odom = OdomMapPose(self.frame, cfg.robot.frames.odom, cn.odom_tf_max_age_s) if cn.odom_tf_max_age_s > 0 else None
        self.pose = ControlPose(self.frame, odom)  # /mapg/pose, or /odom * map -> odom when newer
        self._lock = threading.RLock()
        self._last_tick: float | None = None
        self._offset_s = 0.0  # pose clock -> wall clock (0 with header stamps)
        self._time_source = "none"
        self._zeros_left = 0
        self._last_status = self.follower.status
        self._epoch = 0  # +1 on every stop / cancel: a trajectory received before it never starts after it
        self.trajectory_queue = WorkQueue(1)  # decoded on a worker thread: the Zenoh threads stay free
        self.traj_stamp_ns: int | None = None
        self.ticks = self.missed_deadlines = self.trajectories = self.stops = self.rejected = 0
        self.last_error: str | None = None
        self.last_error_s = 0.0
        self.sent = self.driver.last_sent
        lim = cfg.robot.base
        self.deadline = DeadlinePolicy(1.0 / cfg.control.rate_hz, cn.deadline_s, cn.deadline_hard_s, cn.deadline_misses)
        self.loc_watch = LocalisationWatch(cn.pose_jump_m, cn.pose_jump_deg, lim.linear.velocity, lim.angular.velocity,
                                           lim.linear.acceleration, lim.angular.acceleration)
        self._pose_seen = None  # the pose sample the last tick used (jumps are checked on new ones)
        self._replan_on_fresh = False  # stale localisation halted a trajectory: replan once it is back
        self._stale_since = 0.0
        self.replans = self.consoles_lost = 0
        self._late_logged_s = 0.0
        self.priority = "not changed"  # what nodes/control_process.py obtained, when it runs there
        self.replan_pub = self.bus.publisher(cn.replan_topic, STRING, EVENT_QOS)
        self.teleop = Teleop(cn, self)

        self.state_pub = self.bus.publisher(cn.state_topic, STRING)
        sub = self.bus.subscribe_cdr
        self._subs += [
            sub(cfg.mapping_node.pose_topic, POSE_STAMPED, self.pose),
            sub(cfg.planner_node.trajectory_topic, TRAJECTORY, self._on_trajectory_cdr),
            sub(gn.stop_topic, gn.stop_msgtype, lambda _c, _i: self._halt("stop", "stop requested on the bus")),
            sub(gn.cancel_topic, STRING, self._on_cancel),
            sub(cn.teleop_topic, TWIST, self.teleop.on_cdr),
        ]
        if odom is not None:
            self._subs += [sub(cfg.robot.topics.odom, ODOMETRY, odom.on_odom), sub(cfg.robot.topics.tf, TF_MESSAGE, odom.on_tf)]
        from mapg_robot.bus.presence import PresenceWatch

        self.watch_nodes = frozenset(cn.watch_nodes)
        self.peers = PresenceWatch(self.bus, self._on_peer, on_instance=self._on_instance)
        self.loop = self.every(cfg.control.rate_hz, self._tick, "loop")
        self.thread(self._trajectories, "trajectories")
        self.every(cn.state_hz, self.publish_state, "state")

    # ---------------------------------------------------------------- callbacks
    def _on_trajectory_cdr(self, cdr: bytes, info) -> None:
        with self._lock:
            epoch = self._epoch
        self.trajectory_queue.put((cdr, epoch), len(cdr))

    def _trajectories(self) -> None:
        while not self.stop_event.is_set():
            got = self.trajectory_queue.get(timeout_s=0.1)
            if got is not None:
                self._take_trajectory(*got[0])

    def _take_trajectory(self, cdr: bytes, epoch: int) -> None:
        """Decode a trajectory and follow it (pre-empting), unless a stop / cancel came after it arrived."""
        from mapg_robot.msgs.trajectory import SampledTrajectory

        try:
            msg = deserialize(cdr, TRAJECTORY)
            if msg.header.frame_id != self.frame:
                raise MapgError(f"it is in frame '{msg.header.frame_id}', the follower works in '{self.frame}'")
            traj = SampledTrajectory.from_msg(msg, JOINT) if msg.points else None
        except Exception as exc:  # a bad trajectory replaces the old one with nothing: stop
            self.rejected += 1
            self._halt("cancel", f"a trajectory was rejected: {exc}")
            self._error(f"a trajectory was rejected: {exc}")
            return
        stamp_ns = ns_from_stamp(msg.header.stamp)
        if traj is None:
            self._halt("cancel", "an empty trajectory cancels the motion")
            return
        if lost := self.peers_lost():
            self.rejected += 1
            self._error(f"a trajectory was refused: node(s) {', '.join(lost)} are gone, the base stays stopped")
            return
        with self._lock:
            if epoch != self._epoch:
                self.rejected += 1
                return
            start_s = stamp_ns * 1e-9 + self._offset_s if stamp_ns else None
            self.follower.follow(traj, start_s)
            self._replan_on_fresh = False
            self.traj_stamp_ns = stamp_ns
            self.trajectories += 1
        self.publish_state()

    def peers_lost(self) -> list[str]:
        """Watched peers seen alive and gone now (the base stays stopped while there are any)."""
        return sorted(self.peers.lost() & self.watch_nodes)

    def _on_peer(self, name: str, alive: bool) -> None:
        if name not in self.watch_nodes:
            return
        if alive:
            log.info("control: node %s is alive", name)
            if self._started:  # while the watch is declared it replays live tokens, before self.peers exists
                self.publish_state()
            return
        with self._lock:
            moving = self.follower.active
        if not moving:  # nothing of ours to stop: /cmd_vel stays free for teleop; trajectories are refused
            log.warning("control: node %s went away; trajectories are refused until it is back", name)
            self.publish_state()
            return
        log.warning("control: node %s went away; stopping the base", name)
        self._halt("cancel", f"node '{name}' went away (its process ended or a worker died); the base is stopped")

    def _on_instance(self, name: str, zid: str, alive: bool) -> None:
        """One console's presence token went: stop or continue by `control_node.console_lost`."""
        if name != "console" or alive:
            return
        self.consoles_lost += 1
        self.teleop.console_lost()
        with self._lock:
            moving = self.follower.active
        if moving and self.cn.console_lost == "stop":
            log.warning("control: a console (%s) disconnected while driving; stopping the base", zid)
            self._halt("stop", "a console disconnected while the base was driving (control_node.console_lost: stop)")
        elif moving:
            log.warning("control: a console (%s) disconnected while driving; continuing (console_lost: continue)", zid)

    def on_worker_error(self, name: str) -> None:
        self._halt("cancel", self.failure or f"the {name} thread died")
        super().on_worker_error(name)

    def _on_cancel(self, cdr: bytes, _info) -> None:
        try:
            reason = deserialize(cdr, STRING).data or "cancel requested"
        except Exception:
            reason = "cancel requested"
        self._halt("cancel", reason)

    def _halt(self, kind: str, reason: str) -> None:
        """Stop or cancel, zero sent from this thread at once (whatever the follower's state)."""
        with self._lock:
            self._epoch += 1
            if kind == "stop":
                self.follower.stop(reason)
            else:
                self.follower.cancel(reason)
            self.sent = self.driver.stop()
            self._zeros_left = self.cn.zero_repeats
            self.teleop.halt()
            self.stops += kind == "stop"
            self.replans, self._replan_on_fresh = 0, False  # an operator's stop / cancel ends the goal
        self.publish_state()

    # ---------------------------------------------------------------- the loop
    def _tick(self) -> None:
        now_mono, now = time.monotonic(), time.time()
        replan = None
        with self._lock:
            gap = self.deadline.period_s if self._last_tick is None else now_mono - self._last_tick
            self._last_tick = now_mono
            self.ticks += 1
            verdict = self.deadline.check(gap, self.follower.active)
            self.missed_deadlines = self.deadline.missed
            if verdict == CANCEL:
                cmd = self.follower.cancel(self.deadline.reason(gap))
                log.warning("control: %s; the trajectory is cancelled", self.follower.reason)
            else:
                if verdict == LATE:
                    latest = self.pose.latest
                    self.follower.retime(gap - self.deadline.period_s, None if latest is None else latest.xyyaw)
                    if now_mono - self._late_logged_s > 1.0:  # at most once a second; all in the counters
                        self._late_logged_s = now_mono
                        log.warning("control: %s", self.deadline.late_message(gap))
                # what the collision monitor let through since the last tick paces the reference (a late
                # tick's excess is retime's); held too long at zero: cancel and replan
                self.follower.throttle(self.sent, min(gap, self.deadline.period_s))
                if self.follower.active and self.follower.blocked_s > self.cfg.control.blocked_timeout_s:
                    replan = (f"the collision monitor has held the base for {self.follower.blocked_s:.1f} s "
                              f"(control.blocked_timeout_s){self._held_by()}")
                    cmd = self.follower.cancel(replan)
                    log.warning("control: %s; the trajectory is cancelled", replan)
                else:
                    cmd, replan = self._step(now)
            if self.follower.active:
                self.sent = self.driver.send(cmd, now_mono)
                self._zeros_left = self.cn.zero_repeats
            elif (tele := self.teleop.command(now_mono)) is not None:  # idle: the operator's intent
                self.sent, self._zeros_left = self.driver.send(tele, now_mono), self.cn.zero_repeats
            elif self._zeros_left > 0:
                self.sent = self.driver.stop(now_mono)
                self._zeros_left -= 1
            changed = self.follower.status is not self._last_status
            self._last_status = self.follower.status
        if replan is not None:
            self._request_replan(replan)
        if changed or verdict == LATE or self.teleop.dirty():
            self.publish_state()

    def _step(self, now: float):
        """(the follower's command, a replan reason or None) for the latest pose (under the lock)."""
        from mapg_robot.motion.follower import FollowStatus

        pose = self.pose.latest
        xyyaw, t_pose = None, None
        if pose is not None:
            t_pose, self._time_source = pose_time_s(pose.stamp_ns, pose.recv_ns, self.cn.pose_time,
                                                    self.cn.clock_tolerance_s)
            self._offset_s = t_pose - pose.stamp_ns * 1e-9
            xyyaw = pose.xyyaw
            if pose is not self._pose_seen:
                self._pose_seen = pose
                jump = self.loc_watch.check(t_pose, xyyaw, math.hypot(self.sent.vx, self.sent.vy), self.sent.wz)
                if jump is not None and self.follower.active:
                    return self.follower.cancel(f"{jump}: stopped, replanning from the new pose"), jump
        was_active = self.follower.active
        cmd = self.follower.step(now, xyyaw, t_pose)
        if was_active and self.follower.status is FollowStatus.STALE:  # replan if it comes back soon
            self._replan_on_fresh = "localisation" in self.follower.reason and "future" not in self.follower.reason
            # the silence began with the newest pose there was (stale_after_s before the follower noticed):
            # a window counted from here is bounded by the link's own silence (configs/deploy/robot.yaml)
            self._stale_since = t_pose if t_pose is not None and t_pose <= now else now
        elif self.follower.status is FollowStatus.ARRIVED:
            self.replans = 0
        elif was_active and self.follower.status is FollowStatus.DIVERGED:  # stopped off its path: plan again from here
            return cmd, f"{self.follower.reason}: stopped, replanning from where the robot is"
        if self._replan_on_fresh and now - self._stale_since > self.cn.stale_replan_s:
            self._replan_on_fresh = False  # gone too long: the base stays stopped until a new command
        if (self._replan_on_fresh and self.follower.status is FollowStatus.STALE and t_pose is not None
                and 0.0 <= now - t_pose <= self.cfg.control.stale_after_s):
            self._replan_on_fresh = False
            return cmd, "localisation is back after going stale"
        return cmd, None

    def _request_replan(self, reason: str) -> None:
        """Ask the planner to plan the current goal again from the newest pose (mapg-replan-request/1)."""
        if self.replans >= self.cn.max_replans:
            return self._error(f"{reason}; not replanned ({self.replans} replans in a row, control_node.max_replans):"
                               " the base stays stopped until a new command")
        self.replans += 1
        log.warning("control: %s; asking the planner to replan (%d)", reason, self.replans)
        try:
            self.replan_pub.publish(string_msg(replan_request(reason, self.traj_stamp_ns, self.replans)))
        except MapgError as exc:  # the bus is closing
            log.debug("replan request not published: %s", exc)

    # ---------------------------------------------------------------- state
    def state(self) -> dict[str, Any]:
        """The mapg-control-state/1 record (see the module docstring)."""
        with self._lock:
            f, pose = self.follower, self.pose.latest
            duration = f.traj.duration if f.traj is not None else None
            age = None
            if pose is not None:
                t_pose, _ = pose_time_s(pose.stamp_ns, pose.recv_ns, self.cn.pose_time, self.cn.clock_tolerance_s)
                age = round(time.time() - t_pose, 4)
            return {"schema": STATE_SCHEMA, "stamp_ns": time.time_ns(), "status": f.status.value, "reason": f.reason,
                    "trajectory_stamp_ns": self.traj_stamp_ns, "t_ref_s": round(f.t_ref_s, 3),
                    "duration_s": None if duration is None else round(duration, 3),
                    "progress": None if not duration else round(min(1.0, f.t_ref_s / duration), 4),
                    "tracking_error_m": round(f.error_xy_m, 4), "yaw_error_rad": round(f.error_yaw_rad, 5),
                    "command_sent": [round(float(v), 5) for v in self.sent], "pose_age_s": age, "pose_source": self.pose.source,
                    "pose_time": self._time_source, "ticks": self.ticks, "missed_deadlines": self.missed_deadlines,
                    "missed_in_a_row": self.deadline.consecutive, "max_gap_ms": round(1e3 * self.deadline.max_gap_s, 1),
                    "pose_jumps": self.loc_watch.jumps, "replans": self.replans,
                    "trajectories": self.trajectories, "peers_lost": self.peers_lost(),
                    "collision": getattr(self.driver, "collision_state", lambda: None)(), "teleop": self.teleop.state()}

    def _held_by(self) -> str:
        """What the collision monitor's last check said (': stop, zone 'stop' from scan_left: 12 points ...')."""
        st = getattr(self.driver, "collision_state", lambda: None)()
        if not st or not st.get("reason"):
            return ""
        where = f", zone '{st['polygon']}' from {st['source']}" if st.get("polygon") else ""
        return f": {st['action']}{where}: {st['reason']}"

    def publish_state(self) -> None:
        try:
            self.state_pub.publish(string_msg(json.dumps(self.state(), separators=(",", ":"))))
        except MapgError as exc:  # the bus is closing
            log.debug("control state not published: %s", exc)

    def _error(self, message: str) -> None:
        self.last_error, self.last_error_s = message, time.monotonic()

    def close(self, join_timeout_s: float = 5.0) -> None:
        """Stop the loop, send zero through the driver, then close the node (and an owned bus)."""
        if not self._closed:
            self.stop()
            self.peers.close()
            for timer in self.timers:
                timer.join(join_timeout_s)
            with self._lock:
                if self.follower.active:
                    self.follower.cancel("the control node is shutting down")
                try:
                    self.driver.close()  # sends zero
                except MapgError as exc:
                    log.warning("the zero command at shutdown was not sent: %s", exc)
            self.publish_state()
        super().close(join_timeout_s)

    def status(self) -> NodeStatus:
        st = self.state()
        values = {k: st[k] for k in ("status", "progress", "tracking_error_m", "pose_age_s", "pose_time",
                                     "missed_deadlines", "max_gap_ms", "pose_jumps", "replans", "trajectories")}
        values.update(command_sent=st["command_sent"], stops=self.stops, rejected=self.rejected,
                      peers_lost=",".join(st["peers_lost"]), consoles_lost=self.consoles_lost, priority=self.priority)
        values["collision"] = "off" if st["collision"] is None else str(st["collision"].get("action"))
        if self.failure:
            return NodeStatus(ERROR, self.failure, values)
        if st["peers_lost"]:
            return NodeStatus(ERROR, f"node(s) {', '.join(st['peers_lost'])} gone: the base is stopped", values)
        if self.last_error is not None and time.monotonic() - self.last_error_s < 10.0:
            return NodeStatus(ERROR, self.last_error, values)
        if st["status"] in ("stale", "diverged", "cancelled"):
            return NodeStatus(WARN, f"{st['status']}: {st['reason']}", values)
        return NodeStatus(OK, f"{st['status']}: {st['reason']}", values)
