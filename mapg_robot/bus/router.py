"""A Zenoh router from Python (`mapg bus router`): what rmw_zenohd / zenohd is on a ROS 2 robot.

    with Router(cfg.bus, listen=["tcp/0.0.0.0:7447"]) as r:   # bus.security applied (TLS, usrpwd, ACL)
        r.zid, r.listen, r.transports()                       # who is connected now

The session is opened with `mode: router` from the same settings every other session of the bus gets
(`bus/zconfig.py`, `bus/zsecurity.py`): under `bus.security.profile: secure` it speaks TLS only, asks
for a certificate of the site's CA and enforces the role ACL on every face. Zenoh's own defaults fill
in the rest, as for zenohd (routers route between clients and peers, timestamping on). A listen
endpoint that another process holds is one sentence (never joined: one router per port). A transport to
another router opening or closing is reported to `on_router` (`mapg bus router` prints a line each: how an
outage between the robot's and the edge's routers shows, and their reconnection after it); RUST_LOG shows
Zenoh's own log, as for zenohd.

Closing says goodbye to every connected session. When the link to another router is gone (an outage, the
emulator or Wi-Fi down at shutdown) that goodbye cannot arrive and Zenoh gives up after its close timeout
(10 s) with an error: the router is closed all the same, so `close()` keeps that as `close_note` (one
sentence) instead of raising, and `mapg bus router` still ends with exit 0.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any, Callable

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


@dataclass(frozen=True)
class RouterLink:
    """A transport to another router opened (`up`) or closed (`up` False) at wall time `t` (s)."""

    t: float
    zid: str
    up: bool


class Router:
    """One Zenoh router session (see the module docstring); `close()` ends it (also on exit).

    `on_router(RouterLink)` is called (on a Zenoh thread) whenever a transport to another router opens or
    closes: the robot's and the edge's routers losing each other in an outage and reconnecting after it."""

    def __init__(self, bus: BusConfig, listen: list[str] | None = None, connect: list[str] | None = None,
                 on_router: Callable[[RouterLink], None] | None = None):
        self.config = router_config(bus, listen, connect)
        self._on_router = on_router
        zenoh.try_init_log_from_env()  # RUST_LOG=... shows Zenoh's own log on stderr, as zenohd does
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
        #: why the last close was not clean (its goodbye timed out: the link was gone), else None
        self.close_note: str | None = None
        self._links = self._session.info.declare_transport_events_listener(self._transport_event, history=True)

    def _transport_event(self, ev: zenoh.TransportEvent) -> None:
        if str(ev.transport.whatami).split(".")[-1].lower() != "router" or self._on_router is None:
            return
        try:
            self._on_router(RouterLink(time.time(), str(ev.transport.zid), ev.kind == zenoh.SampleKind.PUT))
        except Exception:  # a callback's bug must not end Zenoh's thread
            log.exception("router: the on_router callback failed")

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
        """End the session; a goodbye that could not be delivered is `close_note`, not an error (module doc)."""
        if self._session.is_closed():
            return
        try:
            self._session.close()
        except zenoh.ZError as exc:
            why = str(exc).split(" at ")[0].rstrip("!. ") or "an error"
            self.close_note = (f"its goodbye could not reach the sessions connected to it ({why}: the link "
                               "to them is gone; they notice by their lease)")
            log.debug("router: close: %s", exc)

    def __enter__(self) -> Router:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
