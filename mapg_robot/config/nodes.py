"""Settings of the live bus nodes (`mapg node ...`): rates, output topics, queue bounds.

Input topics are not repeated here: a node reads the robot's (`robot.topics`, `robot.lidars_2d`,
`robot.lidar_3d`, `robot.camera`) and the mapping front end's (`mapping.odom`) settings, and
the runtime nodes read each other's outputs from the producer's section (the planner reads
`grounding_node.goal_candidates_topic`, the control node `planner_node.trajectory_topic`, all of
them `mapping_node.pose_topic`), so one setting renames a topic for every node.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class MappingNodeConfig(_Strict):
    """`mapping_node`: what the live mapping node publishes, how often, and how much it buffers."""

    map_topic: str = Field("/map", description="nav_msgs/OccupancyGrid in the map frame")
    map_hz: float = Field(1.0, gt=0, le=20, description="Occupancy grid + scene-graph delta rate (Hz of wall time)")
    rooms_period_s: float = Field(5.0, gt=0, le=600, description="Re-segment rooms at most this often (s); the heavy part")
    tf_hz: float = Field(20.0, ge=10, le=200, description="map -> odom on robot.topics.tf (Hz); REP-105 consumers want >= 10")
    pose_topic: str = Field("/mapg/pose", description="geometry_msgs/PoseStamped of base_link in map, one per /odom message")
    graph_updates_topic: str = Field("/mapg/scene_graph/updates",
                                     description="std_msgs/String: JSON scene-graph deltas (docs/scene_graph_schema.md)")
    graph_key: str = Field("mapg/scene_graph", pattern=r"^mapg/[A-Za-z0-9_/]+[A-Za-z0-9_]$",
                           description="Zenoh queryable answering the whole graph (mapg-scene-graph/1 JSON)")
    status_topic: str = Field("/mapg/mapping/status", description="diagnostic_msgs/DiagnosticArray of the node")
    status_hz: float = Field(1.0, gt=0, le=50)
    queue_max_messages: int = Field(5000, ge=10, le=10_000_000,
                                    description="Sensor samples (scans, clouds, images, detections) waiting for the "
                                                "mapping thread before the oldest are dropped")
    queue_max_mb: float = Field(1024.0, gt=0, le=65536, description="Same bound in megabytes of CDR (camera images are big)")
    queue_max_lag_s: float | None = Field(30.0, gt=0, le=3600,
                                          description="Waiting sensor samples this old are dropped, oldest first: "
                                                      "this much sensor time behind the newest of their topic and "
                                                      "as long waiting (a log replayed faster than recorded is not "
                                                      "thinned); None: only the bounds above")
    queue_max_odom_messages: int = Field(100_000, ge=10, le=10_000_000,
                                         description="/odom samples waiting beyond this drop the oldest; bounded apart "
                                                     "from the scans (which go first) so the odometry stays complete; "
                                                     "/tf_static is never dropped")
    auto_sensors: bool = Field(True, description="At start-up, choose the front end and its topics from what the bus "
                                                 "carries when the configured ones are not advertised (mapping/autoconfig/)")
    auto_wait_s: float = Field(3.0, ge=0, le=120, description="How long start-up waits for publishers, and again for "
                                                             "their first samples, before choosing")
    lag_warn_s: float = Field(2.0, gt=0, le=3600,
                              description="Status WARN while the lag (newest received stamp - newest mapped stamp, "
                                          "sensor time) exceeds this")
    lag_error_s: float = Field(10.0, gt=0, le=3600, description="Status ERROR while the lag exceeds this")
    shed_after_s: float = Field(1.0, gt=0, le=3600, description="While samples wait longer than this (wall s), a "
                                "scan, cloud, depth image or CameraInfo with a newer one of its stream waiting is skipped "
                                "undecoded (the wheels moved under half a keyframe step since the last mapped one)")
    snapshot_cpu_share: float = Field(0.25, gt=0, le=1.0, description="While behind, snapshots and room "
                                      "segmentation take at most this share of the mapping CPU")
    reorder_window_s: float = Field(10.0, ge=0, le=60,
                                    description="Feed samples in header-stamp order, waiting for a lagging topic up to "
                                                "this much sensor time (s); Zenoh orders per topic only")
    input_silent_s: float = Field(1.0, gt=0, le=60,
                                  description="An input with nothing for this long (wall s) is not waited for (a dead "
                                              "sensor); must exceed its period")
    idle_snapshot_s: float = Field(1.0, gt=0, le=60,
                                   description="After this long without input, publish a full snapshot (rooms included)")
    rebuild_tol_m: float = Field(0.02, ge=0, le=1.0,
                                 description="Re-integrate the occupancy grid once a keyframe moved more than this (m)")
    rebuild_tol_deg: float = Field(0.3, ge=0, le=10.0, description="Same for keyframe yaw (degrees)")
    rebuild_cpu_share: float = Field(0.15, gt=0, le=1.0, description="Re-integrations take at most this share of "
                                     "wall time: after one that cost c s of CPU the next waits c / share s (new "
                                     "keyframes go in at once, at their optimised poses); idle, it is done at once")

    @model_validator(mode="after")
    def _lag_levels(self) -> "MappingNodeConfig":
        if not self.lag_warn_s < self.lag_error_s:
            raise ValueError("mapping_node.lag_warn_s must be below lag_error_s")
        return self



_RAW_KEY = r"^mapg/[A-Za-z0-9_/]+[A-Za-z0-9_]$"
_STOP_TYPES = Literal["std_msgs/msg/Empty", "std_msgs/msg/String"]


class GroundingNodeConfig(_Strict):
    """`grounding_node`: commands in; results, goal density, goal pose, candidates, stop and cancel out."""

    command_topic: str = Field("/mapg/command", description="std_msgs/String: command text (or JSON {text, id})")
    command_key: str = Field("mapg/command", pattern=_RAW_KEY,
                             description="Zenoh queryable: payload = command text, reply = the grounding result JSON")
    result_topic: str = Field("/mapg/grounding/result", description="std_msgs/String: the result JSON of every command")
    goal_density_topic: str = Field("/mapg/goal_density",
                                    description="nav_msgs/OccupancyGrid: P(x) scaled 0..100 (100 = the peak)")
    goal_pose_topic: str = Field("/mapg/goal_pose", description="geometry_msgs/PoseStamped: the base pose to reach")
    goal_candidates_topic: str = Field("/mapg/goal_candidates",
                                       description="nav_msgs/Path: nav pose first, then the top-k waypoints")
    stop_topic: str = Field("/mapg/stop", description="Published at once for 'stop' / 'halt' commands; the planner "
                            "and control nodes (and the consoles) use it too")
    stop_msgtype: _STOP_TYPES = Field("std_msgs/msg/Empty", description="Type of the stop topic (any message = stop)")
    cancel_topic: str = Field("/mapg/cancel", description="std_msgs/String reason: 'cancel' commands, and motion "
                              "commands that could not be grounded or planned (cancel_on_failure)")
    cancel_on_failure: bool = Field(True, description="A motion command that ends in a clarification or an error "
                                    "cancels the current motion (it was meant to replace it)")
    drive_on_questions: bool = Field(False, description="Also drive to the answer of a question ('where is ...?')")
    result_ledger: bool = Field(False, description="Include the full grounding ledger in the result JSON")
    status_topic: str = Field("/mapg/grounding/status", description="diagnostic_msgs/DiagnosticArray of the node")
    status_hz: float = Field(1.0, gt=0, le=50)
    graph_retry_s: float = Field(1.0, gt=0, le=60, description="Query the scene graph again this often until it answers")
    query_timeout_s: float = Field(10.0, gt=0, le=120, description="Longest a queried command waits for its result")
    queue_max_commands: int = Field(16, ge=1, le=1000, description="Commands waiting beyond this drop the oldest")
    max_command_age_s: float = Field(1.0, gt=0, le=60, description="A command stamped by its console (sent_s, "
                                     "its clock offset) that arrives older than this is refused with one sentence "
                                     "and moves nothing: a link outage held it up (nodes/command_age.py); stops "
                                     "are always executed")
    clarification_timeout_s: float = Field(120.0, gt=0, le=3600,
                                           description="A clarification question waits this long for its answer "
                                                       "(mapg-clarification-answer/1); a new command supersedes it")
    refine_window_s: float = Field(60.0, ge=0, le=3600, description="For this long after a motion command, "
                                   "while the base drives, a new map that lets its nav pose stand nearer the goal "
                                   "point sends the candidates again with that pose first (nodes/goal_refine.py); "
                                   "0 = never")
    refine_gain_m: float = Field(0.15, gt=0, le=5, description="... when the new pose is nearer by more than this")
    refine_stop_m: float = Field(0.3, ge=0, le=5, description="... and the base is still farther than this from "
                                 "the pose it drives to")
    refine_after_arrival_s: float = Field(5.0, ge=0, le=60, description="After an arrival within refine_stop_m of "
                                          "a nav pose more than refine_gain_m from the goal point, the maps of this "
                                          "long (its scans from there) may refine it once more, within "
                                          "refine_window_s of the command; 0 = an arrival is final")


class PlannerNodeConfig(_Strict):
    """`planner_node`: goal candidates in (grounding_node), path, trajectory and the plan outcome out."""

    path_topic: str = Field("/mapg/path", description="nav_msgs/Path: the planned, collision-checked path")
    trajectory_topic: str = Field("/mapg/trajectory", description="trajectory_msgs/MultiDOFJointTrajectory (joint "
                                  "'base'); header stamp = the pose stamp the plan starts from (its t = 0)")
    plan_result_topic: str = Field("/mapg/plan/result", description="std_msgs/String: the plan outcome JSON")
    cancel_on_failure: bool = Field(True, description="A goal that cannot be planned cancels the current motion "
                                    "(on grounding_node.cancel_topic)")
    goal_free_search_m: float = Field(1.0, ge=0, le=10, description="A goal that a new /map blocks while the base "
                                      "drives to it is replaced by the nearest pose within this distance where "
                                      "the footprint fits; none: the motion is cancelled and the plan result asks "
                                      "for a new command")
    max_pose_age_s: float | None = Field(1.0, gt=0, le=60, description="A plan starts from the newest robot pose; "
                                         "one older than this (see pose_time) waits up to pose_wait_s for a fresh "
                                         "one, else the goal is refused with one sentence (after a link outage the "
                                         "pose can be seconds old); None: never judged")
    pose_wait_s: float = Field(1.0, ge=0, le=30, description="How long a goal waits for a fresh pose (s)")
    pose_time: Literal["auto", "header", "receipt"] = Field(
        "auto", description="Clock of that age: 'header' stamps (hosts' clocks synchronised), 'receipt' time, "
        "'auto' = header stamps when within control_node.clock_tolerance_s of their receipt, else not judged (a "
        "replayed log: stamps of another day, and a replay that ended leaves its last pose standing)")
    status_topic: str = Field("/mapg/planner/status", description="diagnostic_msgs/DiagnosticArray of the node")
    status_hz: float = Field(1.0, gt=0, le=50)


class ControlNodeConfig(_Strict):
    """`control_node`: trajectory (planner_node) + pose (mapping_node) in, Twist on robot.base.cmd_vel_topic out.

    The loop rate, gains and safety limits are the `control` section (the follower's)."""

    state_topic: str = Field("/mapg/control/state", description="std_msgs/String JSON: status, errors, command, "
                             "progress; also sent at once on every status change")
    state_hz: float = Field(10.0, gt=0, le=100)
    driver: str = Field("zenoh_base", description="Base driver type from drivers/registry.py")
    placement: Literal["process", "thread"] = Field(
        "process", description="Where `mapg run` runs the control node: 'process' = its own child process "
        "(`mapg node control` with the same resolved config; Python's GIL lets mapping work in one process starve "
        "the loop), 'thread' = in the runtime's process beside the other nodes")
    realtime_priority: int = Field(20, ge=0, le=99, description="SCHED_FIFO priority of the control process when "
                                   "the system permits it (CAP_SYS_NICE / rtprio limit); 0 = do not try")
    nice: int = Field(-10, ge=-20, le=19, description="Nice value tried when SCHED_FIFO is not permitted (a "
                      "negative one needs permission too); what was obtained is logged and in the status")
    deadline_s: float = Field(0.1, gt=0, le=2.0, description="A control tick later than this after the previous "
                              "one is a missed deadline: counted, reported (state, status, log) and the follower "
                              "re-timed (the reference does not jump); it cancels only as below")
    deadline_hard_s: float = Field(0.4, gt=0, le=2.0, description="A gap between ticks beyond this cancels at once "
                                   "with zero velocity; must stay below robot.base.cmd_timeout_s (the base's "
                                   "own stop is the backstop); see nodes/control_policy.py")
    deadline_misses: int = Field(5, ge=1, le=1000, description="This many missed deadlines in a row cancel with "
                                 "zero velocity (the loop is not keeping its rate)")
    pose_jump_m: float = Field(0.3, gt=0, le=10, description="A pose that moves this much further between ticks "
                               "than the base can drive (a large map->odom correction) stops the base and "
                               "asks the planner to replan from the new pose")
    pose_jump_deg: float = Field(20.0, gt=0, le=180, description="The same for the heading (degrees)")
    replan_topic: str = Field("/mapg/replan", description="std_msgs/String JSON (mapg-replan-request/1): the "
                              "control node asks the planner to plan the current goal again from the new pose "
                              "(after a localisation jump, or stale localisation that came back)")
    stale_replan_s: float = Field(5.0, ge=0, le=600, description="Localisation that comes back within this long "
                                  "after going stale replans; later, the base stays stopped until a new command")
    max_replans: int = Field(3, ge=0, le=100, description="Replans asked in a row without a new command or an "
                             "arrival; beyond it the base stays stopped (0 = never replan)")
    console_lost: Literal["stop", "continue"] = Field(
        "stop", description="A console (mapg console: its presence token 'console') that disconnects or dies "
        "while the base drives: 'stop' it with zero velocity, or 'continue' the trajectory")
    zero_repeats: int = Field(5, ge=1, le=100, description="Zero Twists sent after a halt before going quiet (the "
                              "node publishes only while it drives, so teleop may use the topic when idle)")
    teleop_topic: str = Field("/mapg/teleop", description="geometry_msgs/Twist in base_link: a console's velocity "
                              "intent (nodes/teleop.py), sent through the same collision monitor and clamp as the "
                              "follower's commands; consoles never publish on robot.base.cmd_vel_topic")
    teleop_deadman_s: float = Field(0.5, gt=0, le=5, description="A teleop intent older than this is none: the base "
                                    "gets zero (a lost key release, a frozen or disconnected console)")
    teleop_max_linear_mps: float = Field(0.5, gt=0, le=5, description="Teleop intents are clamped to this (m/s), "
                                         "whatever a console sends; the base limits clamp again")
    teleop_max_angular_rps: float = Field(1.0, gt=0, le=10, description="The same for the turn rate (rad/s)")
    teleop_during_trajectory: Literal["refuse", "preempt"] = Field(
        "refuse", description="Teleop while a trajectory runs: 'refuse' it (said in the state), or 'preempt' "
        "(cancel the trajectory, then drive)")
    pose_time: Literal["auto", "header", "receipt"] = Field(
        "auto", description="Clock of pose ages: 'header' stamps (a live robot), 'receipt' time (a replayed log, "
        "stamps from another day), 'auto' = header stamps when within clock_tolerance_s of this clock")
    clock_tolerance_s: float = Field(1.0, gt=0, le=3600)
    odom_tf_max_age_s: float = Field(2.0, ge=0, le=60, description="The follower's pose is also robot.topics.odom "
        "composed with the newest map -> odom on robot.topics.tf (Nav2's TF chain; nodes/odom_pose.py), used while "
        "that correction arrived within this long (s of wall time): a mapping process starved for a second or two "
        "does not stop the base; the newer of it and mapping_node.pose_topic drives. Across a link, keep it at "
        "control.stale_after_s (configs/deploy/robot.yaml) so an outage stops the base as fast as before. "
        "0 = mapping_node.pose_topic only")
    status_topic: str = Field("/mapg/control/status", description="diagnostic_msgs/DiagnosticArray of the node")
    status_hz: float = Field(1.0, gt=0, le=50)
    watch_nodes: list[Literal["mapping", "grounding", "planner"]] = Field(
        ["mapping", "grounding", "planner"],
        description="Peers whose loss (presence token gone: process ended or killed, a worker thread died, "
                    "session closed) stops the base at once; trajectories are refused until they are back. "
                    "Only peers seen alive count, so a set-up without one of them works")

    @model_validator(mode="after")
    def _deadlines(self) -> "ControlNodeConfig":
        if not self.deadline_s < self.deadline_hard_s:
            raise ValueError("control_node.deadline_s must be below deadline_hard_s")
        return self
