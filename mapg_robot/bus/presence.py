"""Which mapg nodes are alive: one Zenoh liveliness token per node, watched by the nodes that care.

    token = declare_presence(bus, "planner")        # while it exists, "planner" is alive
    watch = PresenceWatch(bus, on_change)           # on_change(name, alive) on every join / loss
    PresenceWatch(bus, on_instance=fn)              # fn(name, zid, alive) for every token (two consoles)
    watch.alive() -> {"planner", ...}; token.close(); watch.close()

The token is `mapg/nodes/<domain>/<namespace>/<node>/<zid>` (namespace mangled like rmw_zenoh's).
Zenoh drops a token when its owner undeclares it, when its session closes and when the owner's
process dies (the peer sees its transport close at once; a host that vanishes from the network
is seen after the session lease, bus.lease_ms: 2 s; Zenoh's own 10 s). This is separate from the rmw_zenoh
node token every `Bus` declares: several mapg nodes may share one Bus (`mapg run`), and a node
whose worker died stays in a live process, so each node says it is alive on its own.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh

from mapg_robot.bus import keys
from mapg_robot.bus.session import Bus, _Entity
from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)
PRESENCE_PREFIX = "mapg/nodes"


def _space(bus: Bus) -> str:
    c = bus.config
    return f"{PRESENCE_PREFIX}/{c.domain_id}/{keys.mangle_name(keys._normalize_namespace(c.namespace))}"


def presence_key(bus: Bus, node: str) -> str:
    """The liveliness key of node `node` on this bus's session."""
    if not node or "/" in node or any(ch in node for ch in "*$?#"):
        raise MapgError(f"'{node}' is not a node name (letters, digits, '_' and '-')")
    return f"{_space(bus)}/{node}/{bus.zid}"


def declare_presence(bus: Bus, node: str) -> _Entity:
    """Declare `node` alive on `bus` until the returned handle is closed (or the session ends)."""
    key = presence_key(bus, node)
    token = bus._declare(lambda s: s.liveliness().declare_token(key), f"presence token '{key}'")
    return bus._track(_Entity(bus, [token], key))


class PresenceWatch:
    """Tracks the mapg nodes alive on the bus; `on_change(name, alive)` from a Zenoh thread.

    Several instances of one name (two processes) count separately: a name is alive while any of
    them is. Tokens already alive when the watch starts are reported as joins (Zenoh history).

    While a name seen alive is gone, the watch asks Zenoh for the live tokens every `requery_s`
    (`liveliness().get`) and counts a gone name's token that answers as back: after routers lost each
    other and reconnected the subscriber was sometimes left with a token's DELETE and no PUT after it
    (bench/deploy_link.py, issue 17), so the control node refused every trajectory for nodes that were
    alive. A DELETE that arrives while a query is out wins over that query's answer.
    """

    def __init__(self, bus: Bus, on_change: Callable[[str, bool], None] | None = None,
                 on_instance: Callable[[str, str, bool], None] | None = None, requery_s: float = 0.5):
        if requery_s <= 0:
            raise MapgError(f"a presence re-query every {requery_s:g} s is not a period: give more than 0 s")
        self._on_change, self._on_instance = on_change, on_instance  # on_instance(name, zid, alive): every token
        self._lock = threading.Lock()
        self._instances: dict[str, set[str]] = {}
        self._ever: set[str] = set()
        self._seq = 0  # samples seen; _deleted[(name, zid)] = the sequence number of its last DELETE
        self._deleted: dict[tuple[str, str], int] = {}
        self.requeries = self.restored = 0  # queries made while a name was gone; instances they brought back
        self._bus, self._requery_s = bus, requery_s
        self._prefix = _space(bus) + "/"
        self._expr = expr = self._prefix + "*/*"
        sub = bus._declare(lambda s: s.liveliness().declare_subscriber(expr, self._on_sample, history=True),
                           f"presence subscriber on '{expr}'")
        self._entity = bus._track(_Entity(bus, [sub]))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._requery_loop, name="presence-requery", daemon=True)
        self._thread.start()

    def _split(self, key: zenoh.KeyExpr) -> tuple[str, str]:
        name, _, zid = str(key)[len(self._prefix):].partition("/")
        return name, zid

    def _on_sample(self, sample: zenoh.Sample) -> None:
        name, zid = self._split(sample.key_expr)
        self._apply(name, zid, sample.kind == zenoh.SampleKind.PUT)

    def _requery_loop(self) -> None:
        while not self._stop.wait(self._requery_s) and not self._bus.closed:
            if self.lost():
                self.requery()

    def requery(self) -> int:
        """Ask Zenoh for the live tokens now; count those of gone names as back. Returns how many came back."""
        with self._lock:
            asked_at = self._seq
        try:
            replies = self._bus.session.liveliness().get(self._expr, timeout=max(0.2, self._requery_s))
            samples = [r.ok for r in replies if r.ok is not None]
        except (zenoh.ZError, MapgError) as exc:  # the bus closing under the loop
            log.debug("presence re-query failed: %s", exc)
            return 0
        back = 0
        self.requeries += 1
        for sample in samples:
            name, zid = self._split(sample.key_expr)
            if self._apply(name, zid, True, asked_at):
                log.info("presence: %s (%s) answers the re-query: alive again", name, zid)
                back += 1
        return back

    def _apply(self, name: str, zid: str, joined: bool, asked_at: int | None = None) -> bool:
        """One token joined or left; `asked_at`: a re-query's answer, taken (True) only for a gone instance of a
        name seen before, and not when a DELETE of it arrived while the query was out."""
        with self._lock:
            if asked_at is not None:
                if (name not in self._ever or zid in self._instances.get(name, ())
                        or self._deleted.get((name, zid), -1) > asked_at):
                    return False
                self.restored += 1
            self._seq += 1
            if not joined:
                self._deleted[(name, zid)] = self._seq
            inst = self._instances.setdefault(name, set())
            was_alive = bool(inst)
            (inst.add if joined else inst.discard)(zid)
            now_alive = bool(inst)
            if joined:
                self._ever.add(name)
        calls = [(self._on_instance, (name, zid, joined))] if self._on_instance is not None else []
        if was_alive != now_alive and self._on_change is not None:
            calls.append((self._on_change, (name, now_alive)))
        for fn, args in calls:
            try:
                fn(*args)
            except Exception:  # a watcher bug must not kill the Zenoh thread
                log.exception("presence callback for %s raised", name)
        return True

    def alive(self) -> set[str]:
        """Names with at least one live token now."""
        with self._lock:
            return {n for n, inst in self._instances.items() if inst}

    def lost(self) -> set[str]:
        """Names seen alive since the watch started and gone now."""
        with self._lock:
            return {n for n in self._ever if not self._instances.get(n)}

    def close(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._entity.close()
