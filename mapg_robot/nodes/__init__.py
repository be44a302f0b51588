"""Bus nodes: the Node base (timers, worker queues, status) and the live nodes built on it.

`mapg run -c configs/ai_worker.yaml` runs mapping, grounding and planner in one process and the
control node in a supervised child process of its own, on one bus (`nodes/runtime.py`,
`nodes/control_process.py`); `mapg node mapping|grounding|planner|control` runs one per
process. Every name below is a config field (section.field; rename a topic once, in its
producer's section, and every node follows). Types are ROS 2 Jazzy messages on rmw_zenoh keys;
`mapg/...` names are raw Zenoh keys; JSON records are documented in `nodes/results.py` and
`nodes/control_node.py`.

| Topic / key | Type | From -> to | Config |
|---|---|---|---|
| `/mapg/command` | std_msgs/String (text, or JSON `{"text", "id"}`) | console -> grounding | grounding_node.command_topic |
| `mapg/command` | Zenoh queryable (payload text, reply JSON) | console <-> grounding | grounding_node.command_key |
| `/mapg/grounding/result` | std_msgs/String JSON mapg-grounding-result/1 | grounding -> console, planner | grounding_node.result_topic |
| `/mapg/goal_density` | nav_msgs/OccupancyGrid, P(x) 0..100 (100 = peak) | grounding -> RViz/Foxglove | grounding_node.goal_density_topic |
| `/mapg/goal_pose` | geometry_msgs/PoseStamped | grounding -> console | grounding_node.goal_pose_topic |
| `/mapg/goal_candidates` | nav_msgs/Path: nav pose, then top-k waypoints | grounding -> planner | grounding_node.goal_candidates_topic |
| `/mapg/stop` | std_msgs/Empty (any message = stop) | grounding, console -> planner, control | grounding_node.stop_topic, .stop_msgtype |
| `/mapg/cancel` | std_msgs/String (reason) | grounding, planner -> planner, control | grounding_node.cancel_topic |
| `/mapg/path` | nav_msgs/Path | planner -> console | planner_node.path_topic |
| `/mapg/trajectory` | trajectory_msgs/MultiDOFJointTrajectory (joint `base`) | planner -> control | planner_node.trajectory_topic |
| `/mapg/plan/result` | std_msgs/String JSON mapg-plan-result/1 | planner -> console | planner_node.plan_result_topic |
| `/cmd_vel` | geometry_msgs/Twist (base_link) | control -> base (and planner) | robot.base.cmd_vel_topic |
| `/mapg/teleop` | geometry_msgs/Twist (base_link): operator intent, deadman (nodes/teleop.py) | console -> control | control_node.teleop_topic |
| `/mapg/control/state` | std_msgs/String JSON mapg-control-state/1 | control -> console, planner | control_node.state_topic |
| `/mapg/replan` | std_msgs/String JSON mapg-replan-request/1 (localisation jumped / back) | control -> planner | control_node.replan_topic |
| `/map` | nav_msgs/OccupancyGrid | mapping -> grounding, planner; planner (fixed map) -> console | mapping_node.map_topic |
| `/mapg/pose` | geometry_msgs/PoseStamped (base_link in map) | mapping -> grounding, planner, control | mapping_node.pose_topic |
| `/mapg/scene_graph/updates` | std_msgs/String JSON deltas | mapping -> grounding | mapping_node.graph_updates_topic |
| `mapg/scene_graph` | Zenoh queryable (whole graph JSON) | mapping -> grounding; grounding (fixed map) -> console | mapping_node.graph_key |
| `/mapg/<node>/status` | diagnostic_msgs/DiagnosticArray | every node -> monitors | <node>_node.status_topic |
| `mapg/nodes/<domain>/<ns>/<node>/<zid>` | Zenoh liveliness token (bus/presence.py) | every node -> control | control_node.watch_nodes |
| `mapg/nodes/<domain>/<ns>/console/<zid>` | the same, one per console (ConsoleClient) | console -> control | control_node.console_lost |
| `/navigate_to_pose/_action/*`, `/goal_pose` | NavigateToPose action (rmw_zenoh keys), PoseStamped | nav2 bridge -> Nav2 (`--nav2`) | nav2.action_name, nav2.goal_topic |
| `/mapg/control/state` (source nav2), `/mapg/nav2/status` | String JSON, DiagnosticArray | nav2 bridge -> console | nav2.state_topic, nav2.status_topic |

Faults: a node that dies (process killed, worker thread raised) loses its liveliness token at once;
the control node then stops the base and refuses trajectories until it is back, and the other
nodes keep running (also inside one `mapg run` process). If the control node itself dies, the
base's own command timeout (robot.base.cmd_timeout_s) stops it.

Matching records: a command's `command_id` and `stamp_ns` are in its grounding result; the goal
messages carry `stamp_ns` as header stamp; the plan result repeats both (`goal_stamp_ns`) and
names the trajectory by its header stamp (`trajectory_stamp_ns`), which the control state
reports while following it.
"""
