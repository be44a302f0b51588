"""Build a zenoh.Config from BusConfig, validating endpoints first."""

from __future__ import annotations

import json
import re
import socket
from typing import Any

import zenoh

from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError

_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws)/(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.\-]+):(\d{1,5})(#.*)?$")
_UNIX_ENDPOINT = re.compile(r"^unixsock-stream/.+$")


def validate_endpoint(endpoint: str) -> str:
    """Check a Zenoh locator like 'tcp/127.0.0.1:7447'; raises MapgError otherwise."""
    m = _ENDPOINT.match(endpoint)
    if m is None and not _UNIX_ENDPOINT.match(endpoint):
        raise MapgError(f"'{endpoint}' is not a Zenoh endpoint like 'tcp/192.168.1.10:7447'")
    if m is not None and int(m.group(3)) > 65535:
        raise MapgError(f"endpoint '{endpoint}' has a port above 65535")
    return endpoint


def check_robot_resolves(config: BusConfig) -> None:
    """Raise MapgError in one sentence when `config.robot` is a host name that does not resolve."""
    if not config.robot:
        return
    try:
        socket.getaddrinfo(config.robot, config.robot_port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise MapgError(f"the robot host '{config.robot}' does not resolve ({exc.strerror or exc}): "
                        "give its IP address or a name this machine knows (--robot HOST or MAPG_ROBOT)") from None


def open_error(config: BusConfig, exc: Exception) -> MapgError:
    """The one sentence for a session that did not open (zenoh's message without its source location)."""
    from mapg_robot.bus.zsecurity import refused_sentence, uses_credentials

    detail = str(exc).split("  at ")[0].strip().rstrip(".!")
    if uses_credentials(config) and "Unable to connect" in detail:
        return MapgError(refused_sentence(config))
    if config.robot:
        return MapgError(f"could not reach the robot's rmw_zenoh router at {config.connect_endpoints()[-1]}: "
                         f"is the robot on, rmw_zenohd running there and '{config.robot}' the right host?")
    return MapgError(f"could not open the Zenoh session ({config.mode}, listen={config.listen}, "
                     f"connect={config.connect}): {detail}")


def zenoh_settings(config: BusConfig, secrets: bool = True) -> list[tuple[str, Any]]:
    """(Zenoh config key, value) pairs for `config`: mode, endpoints, multicast scouting and
    `bus.security` (bus/zsecurity.py; the password masked unless `secrets`)."""
    from mapg_robot.bus.zsecurity import security_settings

    connect = config.connect_endpoints()
    for ep in [*config.listen, *connect]:
        validate_endpoint(ep)
    if config.mode == "client" and not connect:
        raise MapgError("a Zenoh client needs a router to connect to: give the robot with --robot HOST "
                        "(or MAPG_ROBOT=HOST), or set bus.connect")
    return [("mode", config.mode), ("listen/endpoints", list(config.listen)), ("connect/endpoints", connect),
            ("scouting/multicast/enabled", config.multicast_scouting), *security_settings(config, secrets)]


def settings_document(settings: list[tuple[str, Any]]) -> dict[str, Any]:
    """The settings as one nested JSON object (a Zenoh config file, e.g. for rmw_zenohd)."""
    doc: dict[str, Any] = {}
    for key, value in settings:
        *parents, leaf = key.split("/")
        node = doc
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return doc


def zenoh_config(config: BusConfig) -> zenoh.Config:
    """The zenoh.Config for `config` (mode, endpoints, multicast scouting, TLS, auth, access control)."""
    settings = zenoh_settings(config)
    check_robot_resolves(config)
    zc = zenoh.Config()
    for key, value in settings:
        try:
            zc.insert_json5(key, json.dumps(value))
        except zenoh.ZError as exc:
            detail = str(exc).split(" at /")[0]
            raise MapgError(f"Zenoh rejected the setting {key}: {detail}") from exc
    return zc
