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

    detail = re.sub(r"\s+at\s+\S+\.rs:\d+", "", str(exc)).strip().rstrip(".!")
    ep = taken_endpoint(exc)
    if ep is not None:
        return MapgError(f"another process already listens on {ep} (address in use): stop it, or listen elsewhere, "
                         f"e.g. MAPG_BUS__LISTEN='[\"tcp/127.0.0.1:7448\"]'" + (
                             "" if config.join_taken_loopback else ", or set bus.join_taken_loopback to join it"))
    if uses_credentials(config) and "Unable to connect" in detail:
        return MapgError(refused_sentence(config))
    if config.robot:
        return MapgError(f"could not reach the robot's rmw_zenoh router at {config.connect_endpoints()[-1]}: "
                         f"is the robot on, rmw_zenohd running there and '{config.robot}' the right host?")
    return MapgError(f"could not open the Zenoh session ({config.mode}, listen={config.listen}, "
                     f"connect={config.connect}): {detail}")


def zenoh_settings(config: BusConfig, secrets: bool = True) -> list[tuple[str, Any]]:
    """(Zenoh config key, value) pairs for `config`: mode, endpoints, multicast scouting, the lease
    (`bus.lease_ms`, `bus.keep_alive`) and `bus.security` (bus/zsecurity.py; the password masked unless `secrets`)."""
    from mapg_robot.bus.zsecurity import security_settings

    connect = config.connect_endpoints()
    for ep in [*config.listen, *connect]:
        validate_endpoint(ep)
    if config.mode == "client" and not connect:
        raise MapgError("a Zenoh client needs a router to connect to: give the robot with --robot HOST "
                        "(or MAPG_ROBOT=HOST), or set bus.connect")
    return [("mode", config.mode), ("listen/endpoints", list(config.listen)), ("connect/endpoints", connect),
            ("scouting/multicast/enabled", config.multicast_scouting),
            ("transport/link/tx/lease", config.lease_ms), ("transport/link/tx/keep_alive", config.keep_alive),
            *security_settings(config, secrets)]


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


_TAKEN = re.compile(r"bound to (\S+?):? \[.*Address already in use")
_LOOPBACK_HOSTS = ("127.", "[::1]", "localhost")
#: how long a process that joins a taken loopback listener waits for it before saying it is not Zenoh
JOIN_TIMEOUT_MS = 3000


def taken_endpoint(exc: Exception) -> str | None:
    """The listen endpoint Zenoh could not bind because another process has it, if that is the error."""
    m = _TAKEN.search(str(exc))
    return m.group(1) if m else None


def join_config(config: BusConfig, exc: Exception) -> BusConfig | None:
    """`config` with a taken loopback listen endpoint turned into a connect endpoint (bus.join_taken_loopback),
    or None when the error is something else or joining is off."""
    ep = taken_endpoint(exc)
    if not config.join_taken_loopback or ep is None or ep not in config.listen:
        return None
    host = ep.partition("/")[2]
    if not host.startswith(_LOOPBACK_HOSTS):
        return None
    # the joiner listens on a free port of the same address, so the hub's gossip lets the joiners connect to
    # each other (a peer does not route between two others)
    free = ep.rsplit(":", 1)[0] + ":0"
    return config.model_copy(update={"listen": [free if e == ep else e for e in config.listen],
                                      "connect": [*config.connect, ep]})


def joining_zenoh_config(config: BusConfig) -> zenoh.Config:
    """zenoh_config for a process joining a loopback hub: fail within JOIN_TIMEOUT_MS if nobody Zenoh answers."""
    zc = zenoh_config(config)
    zc.insert_json5("connect/exit_on_failure", "true")
    zc.insert_json5("connect/timeout_ms", json.dumps(JOIN_TIMEOUT_MS))
    return zc


def zenoh_config(config: BusConfig) -> zenoh.Config:
    """The zenoh.Config for `config` (mode, endpoints, multicast scouting, lease, TLS, auth, access control)."""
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
