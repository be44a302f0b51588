"""Zenoh session settings (rmw_zenoh-compatible)."""

from __future__ import annotations

import ipaddress
import re
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from mapg_robot.config.bus_security import BusSecurity

ROBOT_ENV = "MAPG_ROBOT"
#: The rmw_zenoh router's port (rmw_zenohd, DEFAULT_RMW_ZENOH_ROUTER_CONFIG.json5 listens on tcp/[::]:7447).
RMW_ZENOH_ROUTER_PORT = 7447
#: the lease every session of the bus announces by default (ms; Zenoh's own: 10000, bus/router.py ZENOH_DEFAULTS)
LEASE_MS = 2000
_HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9](?:[A-Za-z0-9\-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9\-]{0,61}[A-Za-z0-9])?)*\.?$")


def check_robot_host(host: str) -> str:
    """A host name, IPv4 or IPv6 address (brackets allowed); raises ValueError in one sentence otherwise."""
    h = host.strip()
    if h.startswith("[") and h.endswith("]"):
        h = h[1:-1]
    try:
        return str(ipaddress.ip_address(h))
    except ValueError:
        pass
    if not _HOSTNAME.match(h) or h.replace(".", "").isdigit():
        raise ValueError(f"the robot host {host!r} is not a host name or an IP address (e.g. ai-worker.local or 192.168.1.10)")
    return h


_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_PATH_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")


def check_endpoint(ep: str) -> str:
    """A Zenoh locator ('tcp/192.168.1.10:7447', 'tls/[::1]:7447', 'unixsock-stream/path', with optional
    '?metadata' / '#config' parts); raises ValueError in one sentence otherwise."""
    proto, sep, rest = ep.partition("/")
    address = rest.split("#", 1)[0].split("?", 1)[0]
    example = "for example tcp/192.168.1.10:7447"
    if not sep or proto not in _IP_PROTOCOLS + _PATH_PROTOCOLS:
        raise ValueError(f"the endpoint {ep!r} does not start with a Zenoh protocol "
                         f"({', '.join(_IP_PROTOCOLS + _PATH_PROTOCOLS)}); {example}")
    if proto in _PATH_PROTOCOLS:
        if not address:
            raise ValueError(f"the endpoint {ep!r} names no path after '{proto}/'")
        return ep
    host, colon, port = address.rpartition(":")
    if not colon or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"the endpoint {ep!r} has no valid port (host:port, 0-65535); {example}")
    bare = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if ":" in bare and not host.startswith("["):
        raise ValueError(f"the endpoint {ep!r} has an IPv6 address without brackets; write tcp/[::1]:7447")
    try:
        ipaddress.ip_address(bare)
    except ValueError:
        if not _HOSTNAME.match(bare):
            raise ValueError(f"the endpoint {ep!r} has no valid host or IP address; {example}") from None
    return ep


_NS_SEGMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_namespace(namespace: str) -> str:
    """'/robot1', 'robot1/' -> '/robot1'; '' or '/' -> '/'; ValueError unless every segment is a ROS name."""
    ns = (namespace or "").strip()
    if ns.strip("/") == "":
        return "/"
    parts = ns.strip("/").split("/")
    bad = next((p for p in parts if not _NS_SEGMENT.match(p)), None)
    if bad is not None:
        raise ValueError(f"the namespace {namespace!r} is not a ROS 2 namespace: {bad!r} must start with a letter "
                         "or '_' and hold only letters, digits and '_' (e.g. /robot1)")
    if parts[0] == "mapg":
        raise ValueError(f"the namespace {namespace!r} starts with 'mapg', which mapg's own topics use")
    return "/" + "/".join(parts)


def robot_endpoint(host: str, port: int = RMW_ZENOH_ROUTER_PORT, proto: str = "tcp") -> str:
    """The Zenoh locator of a robot's rmw_zenoh router: '<proto>/<host>:<port>' (IPv6 in brackets)."""
    h = check_robot_host(host)
    return f"{proto}/[{h}]:{port}" if ":" in h else f"{proto}/{h}:{port}"


class BusConfig(BaseModel):
    """How this process joins the Zenoh bus.

    `domain_id` is the ROS_DOMAIN_ID prefix of every rmw_zenoh key (the AI Worker uses 30).
    Tests use `listen: ["tcp/127.0.0.1:<port>"]` and `multicast_scouting: false`.
    `robot` (or `--robot HOST`, or MAPG_ROBOT=HOST) connects to that robot's rmw_zenoh router.
    """

    model_config = ConfigDict(extra="forbid")

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = Field(default_factory=list, description="Zenoh endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: list[str] = Field(default_factory=list, description="Zenoh endpoints to connect to, e.g. tcp/192.168.1.10:7447")
    robot: str | None = Field(None, description="Host name or IP of the robot whose rmw_zenoh router (rmw_zenohd) to "
                              "connect to: adds tcp/<robot>:<robot_port> to `connect`; set once by --robot or MAPG_ROBOT")
    robot_port: int = Field(RMW_ZENOH_ROUTER_PORT, ge=1, le=65535, description="Port of the robot's rmw_zenoh router")
    domain_id: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID used as the first key segment")
    multicast_scouting: bool = Field(False, description="Discover peers by UDP multicast: off unless asked (as in "
                                     "rmw_zenoh's default configs; anyone on the LAN could answer)")
    join_taken_loopback: bool = Field(
        True, description="When a loopback endpoint in `listen` is taken by another process on this machine (mapg sim "
        "--live, mapg run, a console all with configs/loopback.yaml), connect to it instead of failing: one machine, "
        "one hub, every other process joins it. Off: 'address in use' is an error")
    node_name: str = Field("mapg", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="ROS node name used in liveliness tokens")
    namespace: str = Field("/", description="The robot's namespace (robot.namespace sets it): every topic and mapg/** "
                           "key of this process moves under it, absolute names too (bus/namespace.py); '/' = none")
    global_topics: list[str] = Field(default_factory=list, description="Absolute topic names that stay outside "
                                     "the namespace (ROS's rule for absolute names), e.g. a site-wide /clock")
    transient_local_topics: list[str] = Field(
        default_factory=lambda: ["/tf_static", "/map"],
        description="Topics latched as in every ROS 2 stack: their volatile publishers and subscribers become "
                    "TRANSIENT_LOCAL (a publisher cache serves late joiners, subscribers fetch it on join)")
    transient_local_depth: int = Field(1, ge=1, le=1000, description="Samples cached per publisher of those topics")
    security: BusSecurity = Field(default_factory=BusSecurity, description="TLS / mTLS, user/password and access "
                                  "control, enforced by Zenoh (profile: secure for a site)")
    lease_ms: int = Field(
        LEASE_MS, ge=500, le=3_600_000, description="The lease this session announces (Zenoh's "
        "transport/link/tx/lease, ms): the other end closes the transport after hearing nothing for that long. 2000 "
        "(Zenoh's own 10000): a client across a Wi-Fi link whose router gave it up in an outage is let back in "
        "0.2-0.3 s after the link returns, not seconds later; the routers announce the same (bus/router.py)")
    keep_alive: int = Field(4, ge=1, le=100, description="Keep-alives per lease (transport/link/tx/keep_alive), sent "
                            "when nothing else is: 4, a silence of 3.5 keep-alive periods ends the lease")

    @field_validator("robot")
    @classmethod
    def _robot_host(cls, v: str | None) -> str | None:
        return None if v is None or v.strip() == "" else check_robot_host(v)

    @field_validator("listen", "connect")
    @classmethod
    def _endpoints(cls, v: list[str]) -> list[str]:
        return [check_endpoint(ep) for ep in v]

    @field_validator("namespace")
    @classmethod
    def _namespace(cls, v: str) -> str:
        return check_namespace(v)

    @field_validator("transient_local_topics", "global_topics")
    @classmethod
    def _rooted(cls, v: list[str]) -> list[str]:
        for topic in v:
            if not topic.startswith("/") or topic.endswith("/") or "//" in topic:
                raise ValueError(f"topic {topic!r} is not a fully qualified ROS 2 topic name like /tf_static")
        return v

    @model_validator(mode="after")
    def _keep_alive_period(self) -> BusConfig:
        if self.lease_ms // self.keep_alive < 100:
            raise ValueError(f"bus.keep_alive {self.keep_alive} per lease of {self.lease_ms} ms sends keep-alives "
                             "less than 100 ms apart: give fewer keep-alives or a longer lease")
        return self

    @model_validator(mode="after")
    def _secure_endpoints(self) -> BusConfig:
        if self.security.profile == "secure":
            plain = [ep for ep in [*self.listen, *self.connect] if ep.partition("/")[0] not in ("tls", "quic")]
            if plain:
                raise ValueError(f"bus.security.profile 'secure' allows only tls/ or quic/ endpoints, not {plain[0]!r}")
        return self

    def connect_endpoints(self) -> list[str]:
        """`connect`, plus the robot's router when `robot` is set (tls/ under the secure profile)."""
        eps = list(self.connect)
        if self.robot:
            ep = robot_endpoint(self.robot, self.robot_port, "tls" if self.security.profile == "secure" else "tcp")
            if ep not in eps:
                eps.append(ep)
        return eps
