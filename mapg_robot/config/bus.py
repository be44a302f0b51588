"""Zenoh session settings (rmw_zenoh-compatible)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class BusConfig(BaseModel):
    """How this process joins the Zenoh bus.

    `domain_id` is the ROS_DOMAIN_ID prefix of every rmw_zenoh key (the AI Worker uses 30).
    Tests use `listen: ["tcp/127.0.0.1:<port>"]` and `multicast_scouting: false`.
    """

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=list, description="Zenoh endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: list[str] = Field(default_factory=list, description="Zenoh endpoints to connect to, e.g. tcp/192.168.1.10:7447")
    domain_id: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID used as the first key segment")
    multicast_scouting: bool = Field(True, description="Discover peers by UDP multicast (off for tests on loopback)")
    node_name: str = Field("mapg", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="ROS node name used in liveliness tokens")
    namespace: str = Field("/", description="ROS namespace of this node")
