"""Build a zenoh.Config from BusConfig, validating endpoints first."""

from __future__ import annotations

import json
import re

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


def zenoh_config(config: BusConfig) -> zenoh.Config:
    """The zenoh.Config for `config` (mode, endpoints, multicast scouting)."""
    for ep in [*config.listen, *config.connect]:
        validate_endpoint(ep)
    zc = zenoh.Config()
    try:
        zc.insert_json5("mode", json.dumps(config.mode))
        zc.insert_json5("listen/endpoints", json.dumps(list(config.listen)))
        zc.insert_json5("connect/endpoints", json.dumps(list(config.connect)))
        zc.insert_json5("scouting/multicast/enabled", json.dumps(config.multicast_scouting))
    except zenoh.ZError as exc:
        raise MapgError(f"the Zenoh configuration was rejected: {exc}") from exc
    return zc
