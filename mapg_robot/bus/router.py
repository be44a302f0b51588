"""A Zenoh router from Python (`mapg bus router`): what rmw_zenohd / zenohd is on a ROS 2 robot.

    with Router(cfg.bus, listen=["tcp/0.0.0.0:7447"]) as r:   # bus.security applied (TLS, usrpwd, ACL)
        r.zid, r.listen, r.transports()                       # who is connected now

The session is opened with `mode: router` from the same settings every other session of the bus gets
(`bus/zconfig.py`, `bus/zsecurity.py`): under `bus.security.profile: secure` it speaks TLS only, asks
for a certificate of the site's CA and enforces the role ACL on every face. Zenoh's own defaults fill
in the rest, as for zenohd (routers route between clients and peers, timestamping on). A listen
endpoint that another process holds is one sentence (never joined: one router per port).
"""

from __future__ import annotations

import logging
from typing import Any

import zenoh

from mapg_robot.bus.zconfig import open_error, taken_endpoint, zenoh_config
from mapg_robot.config.bus import BusConfig, check_endpoint
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)


def router_config(bus: BusConfig, listen: list[str] | None = None, connect: list[str] | None = None) -> BusConfig:
    """`bus` as a router's: mode router, `listen` / `connect` when given (else the config's), never joining
    a taken port. Raises MapgError in one sentence for a bad endpoint or a router with nowhere to listen."""
    try:
        eps = [check_endpoint(e) for e in (listen if listen else bus.listen)]
        conn = [check_endpoint(e) for e in (connect if connect is not None else bus.connect)]
        out = BusConfig.model_validate({**bus.model_dump(), "mode": "router", "listen": eps, "connect": conn,
                                        "join_taken_loopback": False, "robot": None})
    except ValueError as exc:
        msg = exc.errors()[0]["msg"] if hasattr(exc, "errors") else str(exc)
        raise MapgError(str(msg).removeprefix("Value error, ")) from None
    if not out.listen:
        raise MapgError("a router needs an endpoint to listen on: give --listen tcp/0.0.0.0:7447 (or bus.listen)")
    return out


class Router:
    """One Zenoh router session (see the module docstring); `close()` ends it (also on exit)."""

    def __init__(self, bus: BusConfig, listen: list[str] | None = None, connect: list[str] | None = None):
        self.config = router_config(bus, listen, connect)
        try:
            self._session = zenoh.open(zenoh_config(self.config))
        except zenoh.ZError as exc:
            ep = taken_endpoint(exc)
            if ep is not None:
                raise MapgError(f"another process already listens on {ep} (address in use; another router?): "
                                "stop it, or give this router another port with --listen") from exc
            raise open_error(self.config, exc) from exc
        self.zid = str(self._session.zid())
        self.listen = list(self.config.listen)
        self.connect = list(self.config.connect)

    @property
    def session(self) -> zenoh.Session:
        return self._session

    def transports(self) -> list[dict[str, Any]]:
        """The sessions connected to this router now: zid and what they are (client, peer, router)."""
        out = []
        try:
            for t in self._session.info.transports():
                out.append({"zid": str(t.zid), "whatami": str(t.whatami).split(".")[-1].lower()})
        except (zenoh.ZError, AttributeError) as exc:  # an older zenoh without transport info
            log.debug("router: no transport info: %s", exc)
        return out

    def close(self) -> None:
        if not self._session.is_closed():
            self._session.close()

    def __enter__(self) -> Router:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
