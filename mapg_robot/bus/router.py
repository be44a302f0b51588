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
Zenoh's own log, as for zenohd. `timing` (LinkTiming: lease, keep-alive, connect retry; `mapg bus router
--lease-ms ...`) sets how soon a router gives up a silent link to another router and connects again: by
default a lease of 2 s instead of Zenoh's 10 s, so a Wi-Fi outage of seconds ends in a fresh transport a few
hundred ms after the link is back instead of waiting out TCP's retransmission backoff (LinkTiming). `mapg bus
router` gives its process 8 receive threads instead of Zenoh's 2 (`apply_runtime`: ZENOH_RUNTIME, unless set;
a process's first session reads it, so an in-process Router of a test keeps its process's): closing a transport
that died in an outage holds one in close(2) for seconds (LinkTiming.rx_threads), and with two closing at once
nothing was read from anyone.

Closing says goodbye to every connected session. When the link to another router is gone (an outage, the
emulator or Wi-Fi down at shutdown) that goodbye cannot arrive and Zenoh gives up after its close timeout
(10 s) with an error: the router is closed all the same, so `close()` keeps that as `close_note` (one
sentence) instead of raising, and `mapg bus router` still ends with exit 0.
"""

from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from typing import Any, Callable

import zenoh

from mapg_robot.bus.zconfig import open_error, taken_endpoint, zenoh_config
from mapg_robot.config.bus import LEASE_MS, BusConfig, check_endpoint
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)
#: Zenoh's runtime settings (RON), an environment variable read once per process, by its first session
RUNTIME_ENV = "ZENOH_RUNTIME"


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
class LinkTiming:
    """How fast a router notices a dead link to another router and connects again (Zenoh's own settings).

    - `lease_ms` (transport/link/tx/lease): the lease this router announces; the other side closes the
      transport when it has heard nothing for that long, and `keep_alive` keep-alives per lease are sent;
    - `retry_*` (connect/retry): after a transport to a `--connect` router closed, the next attempt waits
      `retry_init_ms`, then that times `retry_factor` after each failure, at most `retry_max_ms`;
    - `block_close_ms` (transport/link/tx/queue/congestion_control/block/wait_before_close): a sample that must
      not be dropped (reliable keep-all: BLOCK) waiting that long for room in the queue to another closes the
      transport. Zenoh's 5 s held the robot's router up in an outage: the lease expired at 2 s but the transport
      only closed when a blocked push gave up, after the edge's router had already joined it again, which then
      closed too (data back 2.0-3.2 s after the link instead of 0.3 s; traced with RUST_LOG=zenoh_transport=debug:
      "Unable to push non droppable network message ... Closing transport!"), and the router's clients on the
      robot lost their own sessions meanwhile. 1 s: only a link that moved nothing for a second closes.

    Not in Zenoh's config, the host's: under TLS the robot's router kept the edge router's dead transport past
    its lease (traced with RUST_LOG=zenoh_transport=debug): the lease ended it 2 s into the outage, but closing
    its TLS link waited on the socket, whose send buffer the robot's data had filled, until TCP's next backed-off
    retransmission after the link was back (3.2-6.1 s after the lease); the edge router's reconnection joined
    that stale transport and was closed with it (fresh pose 3.5 s after the link, once not within 30 s; 3 of 7
    outages). With net.ipv4.tcp_retries2=3 on the hosts (the kernel gives a connection up after ~3 s without an
    acknowledgement; its default 15 is ~15 min) the socket errors out within the outage and the close returns
    at once: fresh pose 0.44-0.53 s in 7 of 7 (tests/test_deploy_netns_tls_recovery.py, `mapg bench deploy
    --tcp-retries2 3`). In the open profile 1 of 7 outages over two full runs came back late (3.4 s): the edge
    router's connection attempt itself took 3.2 s (probably the same dead-socket close; not traced).

    The lease is the bus's (`bus.lease_ms`, 2000, `LinkTiming.for_bus`): the routers' clients announce the same
    one, so a router gives up a client cut off by an outage as soon, and the client's return is let in at once.
    Zenoh's defaults (zenohd, rmw_zenohd: ZENOH_DEFAULTS) differ in the lease, 10000 ms, and the block close,
    5000 ms. With the lease a 5 s
    outage of the robot's Wi-Fi kept the transport, and what was sent during it waited for TCP's next
    retransmission, whose timeout doubles while the link is gone (0.2, 0.4, 0.8, 1.6, 3.2 s): data crossed again
    0.3-5.3 s after the link came back (bench/deploy_link.py). With 2000 ms an outage longer than ~2.4 s closes
    the transport (nothing queued in it is delivered late) and the edge's router connects again: data crossed
    0.3-0.37 s after the link came back, under TLS too; a shorter outage keeps the transport and TCP's backoff
    is still short then (up to ~1 s). The connect retry did not matter there (the first attempt is made as
    the transport closes; its SYN is resent each second). A lease is only noticed on silence: keep-alives go
    every lease / keep_alive (500 ms) whatever the traffic, and a silence of 2 s needs 4 losses of one TCP
    segment in a row on a link that loses 0.5 %, or a router starved of the CPU that long."""

    lease_ms: int = LEASE_MS
    keep_alive: int = 4
    retry_init_ms: int = 1000
    retry_max_ms: int = 4000
    retry_factor: float = 2.0
    block_close_ms: int = 1000
    #: Zenoh's receive threads in the router's process (ZENOH_RUNTIME rx worker_threads; Zenoh's own: 2). Closing
    #: a transport whose link died with data unsent blocks the receive thread that closes it in close(2): Zenoh
    #: sets SO_LINGER 10 s on its TCP sockets (compiled in), so close() waits until TCP delivers or is refused
    #: once the link is back (seconds: its backed-off retransmission) or 10 s. With the robot's clients' lease as
    #: short as the routers' (bus.lease_ms), an outage closes the edge router's and a console's transports
    #: together: both of Zenoh's 2 receive threads sat in close() and the router read nothing from anyone, its
    #: local clients too, for 3.0-3.3 s after the link was back (gdb: rx-0, rx-1 in close() from drop of
    #: LinkUnicastTcp; 6 of 8 outages). One thread per session that can drop at once (the edge's router, the
    #: consoles across the link) plus one: 8.
    rx_threads: int = 8

    def __post_init__(self) -> None:
        if self.lease_ms < 500 or self.keep_alive < 1 or self.lease_ms // self.keep_alive < 100:
            raise MapgError(f"a lease of {self.lease_ms} ms with {self.keep_alive} keep-alives per lease is too short: "
                            "give at least 500 ms and keep-alives at least 100 ms apart")
        if self.block_close_ms < 100:
            raise MapgError(f"a block close of {self.block_close_ms} ms would close a link at the first burst: "
                            "give at least 100 ms")
        if not 2 <= self.rx_threads <= 64:
            raise MapgError(f"{self.rx_threads} receive threads: give 2 to 64 (Zenoh's own is 2)")
        if not 0 < self.retry_init_ms <= self.retry_max_ms or self.retry_factor < 1.0:
            raise MapgError(f"the connect retry ({self.retry_init_ms} ms, at most {self.retry_max_ms} ms, "
                            f"x{self.retry_factor:g}) must start above 0, not exceed its maximum and not shrink")

    @classmethod
    def for_bus(cls, bus: BusConfig, **given: Any) -> LinkTiming:
        """The timing of a router of `bus`: its lease and keep-alives (`bus.lease_ms`, `bus.keep_alive`, what
        every session of the bus announces), the rest LinkTiming's; `given` (not None) overrides either."""
        base = {"lease_ms": bus.lease_ms, "keep_alive": bus.keep_alive}
        return cls(**{**base, **{k: v for k, v in given.items() if v is not None}})

    def settings(self) -> list[tuple[str, Any]]:
        """(Zenoh config key, value) pairs."""
        return [("transport/link/tx/lease", self.lease_ms), ("transport/link/tx/keep_alive", self.keep_alive),
                ("transport/link/tx/queue/congestion_control/block/wait_before_close", 1000 * self.block_close_ms),
                ("connect/retry", {"period_init_ms": self.retry_init_ms, "period_max_ms": self.retry_max_ms,
                                   "period_increase_factor": self.retry_factor})]


    def runtime_env(self) -> dict[str, str]:
        """The environment a router process needs for `rx_threads` (Zenoh reads it when it starts its runtime)."""
        return {RUNTIME_ENV: f"(rx: (worker_threads: {self.rx_threads}))"}


#: Zenoh's own defaults (zenohd and rmw_zenohd without a config saying otherwise)
ZENOH_DEFAULTS = LinkTiming(lease_ms=10000, block_close_ms=5000, rx_threads=2)


def apply_runtime(timing: LinkTiming) -> bool:
    """Set `timing`'s receive threads for this process unless ZENOH_RUNTIME is set already (the caller's); True
    when set. Too late when this process already opened a Zenoh session (its runtime is made then)."""
    if RUNTIME_ENV in os.environ:
        return False
    os.environ.update(timing.runtime_env())
    return True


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
                 on_router: Callable[[RouterLink], None] | None = None, timing: LinkTiming | None = None):
        self.config = router_config(bus, listen, connect)
        self.timing = timing if timing is not None else LinkTiming.for_bus(self.config)
        self._on_router = on_router
        zenoh.try_init_log_from_env()  # RUST_LOG=... shows Zenoh's own log on stderr, as zenohd does
        zc = zenoh_config(self.config)
        for key, value in self.timing.settings():
            zc.insert_json5(key, json.dumps(value))
        try:
            self._session = zenoh.open(zc)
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
