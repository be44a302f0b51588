"""A small typed pub/sub layer over one Zenoh session, wire-compatible with rmw_zenoh (Jazzy).

ROS topics use rmw_zenoh keys, CDR payloads, the 33-byte attachment and liveliness tokens, so
`ros2 topic list/echo` on an rmw_zenoh system sees and reads our endpoints. Our own non-ROS
channels (raw bytes, JSON queryables) live under `mapg/**`.
"""

from __future__ import annotations

import atexit
import dataclasses
import itertools
import json
import logging
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any

import zenoh

from mapg_robot.bus import keys, namespace as ns_
from mapg_robot.bus.endpoints import Publisher, Subscription, _Entity, declare_subscriber
from mapg_robot.bus.keys import DEFAULT_QOS, Attachment, EntityKind, QosProfile
from mapg_robot.bus.types import (
    AnyCallback,
    BusStats,
    CdrCallback,
    MsgCallback,
    QueryHandler,
    RawCallback,
    SampleInfo,
    SentSample,  # noqa: F401 (re-exported by mapg_robot.bus)
)
from mapg_robot.bus.zconfig import join_config, joining_zenoh_config, open_error, zenoh_config
from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import deserialize, msg_class, normalize_type, rihs01

log = logging.getLogger(__name__)

RAW_PREFIX = "mapg/"


#: Sessions not closed yet. zenoh-python runs subscriber callbacks on non-daemon Python threads that
#: end only when their session closes, and the interpreter joins non-daemon threads before `atexit`
#: handlers run: an exception that skips `close()` would leave a CLI or test process hanging at exit.
#: `threading._register_atexit` (what concurrent.futures uses) runs before that join.
_OPEN_BUSES: weakref.WeakSet[Bus] = weakref.WeakSet()


def _close_open_buses() -> None:
    for bus in list(_OPEN_BUSES):
        try:
            bus.close()
        except Exception as exc:  # exiting anyway: never let one session keep the others open
            log.debug("closing a Zenoh session at exit failed: %s", exc)


try:
    threading._register_atexit(_close_open_buses)  # type: ignore[attr-defined]
except (AttributeError, RuntimeError):  # another Python: the plain atexit hook is the best left
    atexit.register(_close_open_buses)


class Bus:
    """One Zenoh session acting as one ROS node (`config.node_name` in `config.namespace`)."""

    def __init__(self, config: BusConfig):
        self.config = config
        self.stats = BusStats()
        self._lock = threading.Lock()
        self._entities: list[_Entity] = []
        self._ids = itertools.count()  # entity ids, unique in the session (views share them)
        self._closed = False
        self._parent: Bus | None = None
        if (ns := ns_.normalize_namespace(config.namespace)) != config.namespace:  # a copy made without validation
            self.config = config = config.model_copy(update={"namespace": ns})
        try:
            self._session = zenoh.open(zenoh_config(config))
        except zenoh.ZError as exc:
            joined = join_config(config, exc)  # a loopback hub already runs on this machine: join it
            if joined is None:
                raise open_error(config, exc) from exc
            try:
                self._session = zenoh.open(joining_zenoh_config(joined))
            except zenoh.ZError:
                raise MapgError(f"another process listens on {joined.connect[-1]} but does not answer as a Zenoh "
                                "peer: stop it or give this one another port (bus.listen)") from exc
            log.info("bus: %s is taken by another process on this machine; joined it instead",
                     joined.connect[-1])
            self.config = config = joined
        self.zid = str(self._session.zid())
        try:
            self._declare_node()
        except MapgError:
            self._session.close()
            raise
        _OPEN_BUSES.add(self)

    def _declare_node(self) -> None:
        c = self.config
        self.node_id = self._new_entity_id()
        node_key = keys.node_liveliness_key(c.domain_id, self.zid, self.node_id, c.namespace, c.node_name)
        token = self._declare(lambda s: s.liveliness().declare_token(node_key), f"node token '{node_key}'")
        self._entities.append(_Entity(self, [token], node_key))

    def in_namespace(self, namespace: str) -> Bus:
        """This session as a node of the robot in `namespace` (a console commanding one robot of several):
        its own node token, topics and mapg/** keys under that namespace (bus/namespace.py); `close()` on
        it undeclares what it declared and leaves the session open; closing this bus closes it too."""
        self._check_open()
        view = object.__new__(Bus)
        view.config = self.config.model_copy(update={"namespace": ns_.normalize_namespace(namespace)})
        view.stats, view._lock, view._entities, view._ids = self.stats, threading.Lock(), [], self._ids
        view._closed, view._parent, view._session, view.zid = False, self, self._session, self.zid
        view._declare_node()
        return self._track(view)

    @property
    def namespace(self) -> str:
        """The robot namespace this bus resolves names in ('/' when there is none)."""
        return self.config.namespace

    def resolve(self, topic: str) -> str:
        """The fully qualified name of `topic` on this bus (bus/namespace.py `resolve_topic`)."""
        return ns_.resolve_topic(topic, self.config.namespace, self.config.global_topics)

    def raw_key(self, key: str) -> str:
        """The Zenoh key of a `mapg/...` key on this bus (under its namespace)."""
        return ns_.raw_key(key, self.config.namespace)

    # -- lifecycle -----------------------------------------------------------------------------
    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        """True after `close()` (of this bus, or of the session's bus for a namespace view)."""
        return self._closed or (self._parent is not None and self._parent.closed)

    @property
    def session(self) -> zenoh.Session:
        """The underlying Zenoh session (for tools needing more than this layer)."""
        self._check_open()
        return self._session

    def close(self) -> None:
        """Undeclare every token, publisher, subscriber and queryable, then close the session."""
        if self._closed:
            return
        with self._lock:
            entities = list(reversed(self._entities))
        for entity in entities:
            entity.close()
        self._closed = True
        if self._parent is not None:  # a namespace view: the session belongs to its parent
            self._parent._forget(self)
            return
        _OPEN_BUSES.discard(self)
        try:
            self._session.close()
        except zenoh.ZError as exc:
            log.debug("closing the Zenoh session failed: %s", exc)

    # -- ROS topics ----------------------------------------------------------------------------
    def publisher(self, topic: str, msgtype: str, qos: QosProfile = DEFAULT_QOS) -> Publisher:
        """Declare a publisher of `msgtype` ('pkg/msg/Name') on `topic` (relative names use the namespace)."""
        self._check_open()
        full_type = normalize_type(msgtype)
        msg_class(full_type)
        fq = self.resolve(topic)
        return self._track(Publisher(self, fq, full_type, self.effective_qos(fq, qos), self._new_entity_id(),
                                     urgent=self._urgent(topic)))

    def _urgent(self, topic: str) -> bool:
        """Whether `topic` is a stop topic (bus.security.roles.stop_topics): its samples go twice, express
        (bus/endpoints.py), and this Bus's subscribers drop the copy."""
        return topic in self.config.security.roles.stop_topics

    def subscribe(self, topic: str, msgtype: str, callback: MsgCallback, qos: QosProfile = DEFAULT_QOS) -> Subscription:
        """Subscribe on the exact rmw_zenoh key; `callback(msg, info)` gets decoded messages."""
        full_type = normalize_type(msgtype)

        def on_cdr(cdr: bytes, info: SampleInfo) -> None:
            try:
                msg = deserialize(cdr, full_type)
            except Exception as exc:  # any decoder failure: count it, keep the session alive
                self._count("decode_errors")
                log.warning("dropping a sample on %s that does not decode as %s: %s", info.key, full_type, exc)
                return
            callback(msg, info)

        return self.subscribe_cdr(topic, full_type, on_cdr, qos)

    def subscribe_cdr(self, topic: str, msgtype: str, callback: CdrCallback, qos: QosProfile = DEFAULT_QOS) -> Subscription:
        """Like `subscribe` but `callback(cdr_bytes, info)` gets the raw CDR, undecoded."""
        self._check_open()
        full_type = normalize_type(msgtype)
        msg_class(full_type)
        fq = self.resolve(topic)
        key = keys.topic_key(self.config.domain_id, fq, full_type)
        qos = self.effective_qos(fq, qos)
        lv_key = self._endpoint_token(EntityKind.SUBSCRIPTION, self._new_entity_id(), fq, full_type, qos)
        handler = self._sample_handler(lambda info: callback(info.cdr, info), once=self._urgent(topic))
        what = "transient_local subscriber" if qos.transient_local else "subscriber"
        sub = self._declare(lambda s: declare_subscriber(s, key, handler, qos), f"{what} on '{key}'")
        token = self._declare(lambda s: s.liveliness().declare_token(lv_key), f"liveliness token '{lv_key}'")
        return self._track(Subscription(self, key, [token, sub], lv_key, qos))

    def effective_qos(self, topic: str, qos: QosProfile) -> QosProfile:
        """`qos`, made TRANSIENT_LOCAL (depth `bus.transient_local_depth`) when `topic` is one of
        `bus.transient_local_topics` (/tf_static and /map by default, latched in every ROS 2 stack)
        and `qos` is volatile: every publisher of those topics keeps its last sample for late joiners
        and every subscriber fetches it, whoever declared them."""
        if qos.transient_local or topic not in {self.resolve(t) for t in self.config.transient_local_topics}:
            return qos
        return dataclasses.replace(qos, durability=keys.DURABILITY_TRANSIENT_LOCAL, depth=self.config.transient_local_depth)

    def subscribe_any(self, topic_pattern: str, callback: AnyCallback) -> Subscription:
        """Every ROS topic under `<domain>/<topic_pattern>` ('**' = all); `callback(topic_key, info)`.

        No liveliness token is declared (a passive tap, like a recorder).
        """
        self._check_open()
        key = keys.topic_key_pattern(self.config.domain_id, ns_.topic_pattern(topic_pattern, self.config.namespace))

        def on_info(info: SampleInfo) -> None:
            try:
                parsed = keys.parse_topic_key(info.key)
            except MapgError:
                self._count("foreign_keys")
                log.debug("ignoring non-rmw_zenoh key %s", info.key)
                return
            callback(parsed, info)

        sub = self._declare(lambda s: s.declare_subscriber(key, self._sample_handler(on_info)), f"subscriber on '{key}'")
        return self._track(Subscription(self, key, [sub]))

    # -- raw mapg/** channels ------------------------------------------------------------------
    def put_raw(self, key: str, payload: bytes | str, encoding: str | None = None) -> None:
        """Put bytes (or UTF-8 text) on a `mapg/...` key."""
        self._check_open()
        try:
            self._session.put(self.raw_key(key), payload, encoding=encoding)
        except zenoh.ZError as exc:
            raise MapgError(f"put on '{key}' failed: {exc}") from exc
        self._count("published")

    def subscribe_raw(self, key: str, callback: RawCallback) -> Subscription:
        """Subscribe to a `mapg/...` key expression (wildcards allowed); `callback(key, payload)`."""
        self._check_open()
        raw = self.raw_key(key)
        handler = self._sample_handler(lambda info: callback(info.key, info.cdr), parse_attachment=False)
        sub = self._declare(lambda s: s.declare_subscriber(raw, handler), f"subscriber on '{raw}'")
        return self._track(Subscription(self, raw, [sub]))

    def queryable(self, key: str, handler: QueryHandler) -> Subscription:
        """Serve queries on a `mapg/...` key; `handler(key, payload)` returns bytes, str, or JSON-able dict/list.

        A handler exception is logged and sent back as a query error reply.
        """
        self._check_open()
        raw = self.raw_key(key)

        def on_query(query: zenoh.Query) -> None:
            qkey = str(query.key_expr)
            payload = query.payload.to_bytes() if query.payload is not None else None
            try:
                result = handler(qkey, payload)
                if isinstance(result, (dict, list)):
                    query.reply(qkey, json.dumps(result), encoding="application/json")
                elif result is not None:
                    query.reply(qkey, result)
            except Exception as exc:  # report to the caller instead of killing the Zenoh thread
                self._count("callback_errors")
                log.warning("queryable %s failed: %s", qkey, exc)
                query.reply_err(f"{type(exc).__name__}: {exc}")

        q = self._declare(lambda s: s.declare_queryable(raw, on_query), f"queryable on '{raw}'")
        return self._track(Subscription(self, raw, [q]))

    def query(self, key: str, payload: bytes | str | None = None, timeout_s: float = 2.0) -> bytes:
        """Query a `mapg/...` key and return the first reply's payload.

        Retries until `timeout_s` while no queryable answers (one may still be propagating);
        raises MapgError on an error reply or on timeout.
        """
        self._check_open()
        raw = self.raw_key(key)
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            try:
                for reply in self._session.get(raw, payload=payload, timeout=remaining):
                    if reply.ok is not None:
                        return reply.ok.payload.to_bytes()
                    raise MapgError(f"query on '{raw}' failed: {reply.err.payload.to_string()}")
            except zenoh.ZError as exc:
                raise MapgError(f"query on '{raw}' failed: {exc}") from exc
            time.sleep(min(0.01, max(0.0, deadline - time.monotonic())))
        raise MapgError(f"no reply to the query on '{raw}' within {timeout_s:g} s")

    def query_json(self, key: str, payload: Any = None, timeout_s: float = 2.0) -> Any:
        """`query` with a JSON-encoded payload (unless bytes/str) and a JSON-decoded reply."""
        body = payload if payload is None or isinstance(payload, (bytes, str)) else json.dumps(payload)
        data = self.query(key, body, timeout_s)
        try:
            return json.loads(data)
        except ValueError as exc:
            raise MapgError(f"the reply on '{key}' is not JSON: {exc}") from exc

    # -- internals -----------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self.closed:
            raise MapgError("the bus is closed")

    def _new_entity_id(self) -> int:
        with self._lock:
            return next(self._ids)

    def _endpoint_token(self, kind: EntityKind, entity_id: int, topic: str, msgtype: str, qos: QosProfile) -> str:
        c = self.config
        return keys.endpoint_liveliness_key(c.domain_id, self.zid, self.node_id, entity_id, kind, c.namespace,
                                            c.node_name, topic, msgtype, rihs01(msgtype), qos)

    def _declare(self, fn: Callable[[zenoh.Session], Any], what: str) -> Any:
        try:
            return fn(self._session)
        except zenoh.ZError as exc:
            raise MapgError(f"could not declare the {what}: {exc}") from exc

    def _track(self, entity: Any) -> Any:
        with self._lock:
            self._entities.append(entity)
        return entity

    def _forget(self, entity: _Entity) -> None:
        with self._lock:
            if entity in self._entities:
                self._entities.remove(entity)

    def _count(self, field: str) -> None:
        with self._lock:
            setattr(self.stats, field, getattr(self.stats, field) + 1)

    def _sample_handler(self, deliver: Callable[[SampleInfo], None], parse_attachment: bool = True,
                        once: bool = False):
        """Wrap `deliver` so a bad sample or a raising callback never reaches Zenoh's thread; `once`: a sample
        with the gid and sequence number of the one before it from that publisher (an urgent copy) is dropped."""
        last: dict[bytes, int] = {}

        def on_sample(sample: zenoh.Sample) -> None:
            recv_ns = time.time_ns()
            if sample.kind != zenoh.SampleKind.PUT:
                return
            key = str(sample.key_expr)
            att = None
            if parse_attachment and sample.attachment is not None:
                try:
                    att = Attachment.from_bytes(sample.attachment.to_bytes())
                except MapgError as exc:
                    log.debug("sample on %s: %s", key, exc)
            if once and att is not None:
                if last.get(att.source_gid) == att.sequence_number:
                    return
                last[att.source_gid] = att.sequence_number
            self._count("received")
            try:
                deliver(SampleInfo(key, att, recv_ns, sample.payload.to_bytes()))
            except Exception:  # a user callback bug must not kill the session
                self._count("callback_errors")
                log.exception("subscriber callback for %s raised", key)

        return on_sample

