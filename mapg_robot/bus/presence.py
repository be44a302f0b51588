"""Which mapg nodes are alive: one Zenoh liveliness token per node, watched by the nodes that care.

    token = declare_presence(bus, "planner")        # while it exists, "planner" is alive
    watch = PresenceWatch(bus, on_change)           # on_change(name, alive) on every join / loss
    PresenceWatch(bus, on_instance=fn)              # fn(name, zid, alive) for every token (two consoles)
    watch.alive() -> {"planner", ...}; token.close(); watch.close()

The token is `mapg/nodes/<domain>/<namespace>/<node>/<zid>` (namespace mangled like rmw_zenoh's).
Zenoh drops a token when its owner undeclares it, when its session closes and when the owner's
process dies (the peer sees its transport close at once; a host that vanishes from the network
is seen after the session lease, 10 s by Zenoh's default). This is separate from the rmw_zenoh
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
    """

    def __init__(self, bus: Bus, on_change: Callable[[str, bool], None] | None = None,
                 on_instance: Callable[[str, str, bool], None] | None = None):
        self._on_change, self._on_instance = on_change, on_instance  # on_instance(name, zid, alive): every token
        self._lock = threading.Lock()
        self._instances: dict[str, set[str]] = {}
        self._ever: set[str] = set()
        self._prefix = _space(bus) + "/"
        expr = self._prefix + "*/*"
        sub = bus._declare(lambda s: s.liveliness().declare_subscriber(expr, self._on_sample, history=True),
                           f"presence subscriber on '{expr}'")
        self._entity = bus._track(_Entity(bus, [sub]))

    def _on_sample(self, sample: zenoh.Sample) -> None:
        rest = str(sample.key_expr)[len(self._prefix):]
        name, _, zid = rest.partition("/")
        joined = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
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

    def alive(self) -> set[str]:
        """Names with at least one live token now."""
        with self._lock:
            return {n for n, inst in self._instances.items() if inst}

    def lost(self) -> set[str]:
        """Names seen alive since the watch started and gone now."""
        with self._lock:
            return {n for n in self._ever if not self._instances.get(n)}

    def close(self) -> None:
        self._entity.close()
