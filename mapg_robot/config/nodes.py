"""Settings of the live bus nodes (`mapg node ...`): rates, output topics, queue bounds.

Input topics are not repeated here: a node reads the robot's (`robot.topics`, `robot.lidars_2d`,
`robot.lidar_3d`, `robot.camera`) and the mapping front end's (`mapping.odom`) settings.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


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
    queue_max_messages: int = Field(20000, ge=10, le=10_000_000,
                                    description="Messages waiting for the mapping thread before the oldest are dropped")
    queue_max_mb: float = Field(1024.0, gt=0, le=65536, description="Same bound in megabytes of CDR (camera images are big)")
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
