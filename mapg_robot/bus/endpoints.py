"""The entities a Bus declares: publishers, subscriptions, and how each QoS maps onto Zenoh.

As rmw_zenoh (Jazzy) does it (rmw_publisher_data.cpp `PublisherData::make`,
rmw_subscription_data.cpp `SubscriptionData::init`):

- every publisher is a Zenoh publisher with reliability from the QoS and congestion control BLOCK
  only for reliable + keep-all (else DROP);
- a TRANSIENT_LOCAL publisher is a zenoh-ext AdvancedPublisher with a cache of `depth` samples and
  publisher detection (a liveliness token `<key>/@adv/pub/<zid>/<eid>/...` late subscribers find),
  plus sample-miss detection with a sporadic heartbeat every 500 ms when it is reliable;
- a TRANSIENT_LOCAL subscription is an AdvancedSubscriber that queries the caches of the publishers
  already there and of those that appear later (history, `max_samples = depth`), with subscriber
  detection, and recovers missed samples by heartbeat when it is reliable;
- the gid in every attachment is the XXH3-128 hash of the entity's liveliness key (`keys.entity_gid`).

A publisher on a stop topic (`urgent`: bus.security.roles.stop_topics, /mapg/stop and /mapg/cancel) is
express at REAL_TIME priority (not batched, ahead of data in Zenoh's queues) and puts each sample twice.
A STOP is one small TCP segment, often the only one in flight on a console's connection: when the link
loses it, only TCP's loss probe or retransmission timer resends it (130-270 ms on the emulated Wi-Fi,
bench/deploy_link.py). The copy right behind it makes the receiver acknowledge out of order, and TCP resends
the lost one within about a round trip. The Bus's own subscribers on those topics drop the copy (same gid
and sequence number: `session.Bus`); another rmw_zenoh subscriber sees a stop twice, which is still one stop.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any

import zenoh
import zenoh.ext as zext

from mapg_robot.bus import keys
from mapg_robot.bus.keys import Attachment, EntityKind, QosProfile
from mapg_robot.bus.types import SentSample
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import serialize

if TYPE_CHECKING:
    from mapg_robot.bus.session import Bus

log = logging.getLogger(__name__)

#: rmw_publisher_data.cpp SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD (ms) for reliable + transient_local.
HEARTBEAT_PERIOD_S = 0.5


def _undeclare(handle: Any, attempts: int = 200) -> None:
    """Undeclare a Zenoh entity. A callback thread still inside it (a subscriber callback publishing on
    this publisher when the bus closes) makes the binding raise "Already borrowed": that put ends
    within microseconds, so try again until it has (seen once in a CI run of the bus benchmark)."""
    for _ in range(attempts):
        try:
            handle.undeclare()
            return
        except zenoh.ZError as exc:  # session already closed: nothing left to undeclare
            log.debug("undeclare failed: %s", exc)
            return
        except RuntimeError as exc:
            if "borrow" not in str(exc):
                raise
            time.sleep(0.005)
    log.warning("could not undeclare a Zenoh entity: a callback kept it busy")


class _Entity:
    """Something the Bus must undeclare on close."""

    def __init__(self, bus: Bus, handles: list[Any], liveliness_key: str | None = None):
        self._bus = bus
        self._handles = handles
        self.liveliness_key = liveliness_key
        self.closed = False

    @property
    def gid(self) -> bytes | None:
        """rmw_zenoh's gid of this entity (hash of its liveliness key); None without a token."""
        return keys.entity_gid(self.liveliness_key) if self.liveliness_key else None

    def close(self) -> None:
        """Undeclare the Zenoh entities (token first, like rmw_zenoh)."""
        if self.closed:
            return
        self.closed = True
        for handle in self._handles:
            _undeclare(handle)
        self._bus._forget(self)


class Subscription(_Entity):
    """A declared subscriber (and its liveliness token, for ROS topics)."""

    def __init__(self, bus: Bus, key: str, handles: list[Any], liveliness_key: str | None = None,
                 qos: QosProfile | None = None):
        super().__init__(bus, handles, liveliness_key)
        self.key = key
        self.qos = qos


def _reliability(qos: QosProfile) -> zenoh.Reliability:
    return zenoh.Reliability.RELIABLE if qos.reliability == keys.RELIABILITY_RELIABLE else zenoh.Reliability.BEST_EFFORT


def _congestion(qos: QosProfile) -> zenoh.CongestionControl:
    block = qos.reliability == keys.RELIABILITY_RELIABLE and qos.history == keys.HISTORY_KEEP_ALL
    return zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP


def declare_subscriber(session: zenoh.Session, key: str, handler: Any, qos: QosProfile) -> Any:
    """A plain Zenoh subscriber, or for TRANSIENT_LOCAL an AdvancedSubscriber that fetches history."""
    if not qos.transient_local:
        return session.declare_subscriber(key, handler)
    recovery = (zext.RecoveryConfig(periodic_queries=None, heartbeat=True)
                if qos.reliability == keys.RELIABILITY_RELIABLE else None)
    return zext.declare_advanced_subscriber(
        session, key, handler,
        history=zext.HistoryConfig(detect_late_publishers=True, max_samples=max(1, qos.depth)),
        recovery=recovery, subscriber_detection=True)


class Publisher(_Entity):
    """An rmw_zenoh-conformant publisher: gid from its token, sequence numbers from 1, liveliness token.

    With a TRANSIENT_LOCAL QoS it keeps the last `qos.depth` samples for late joiners.
    """

    def __init__(self, bus: Bus, topic: str, msgtype: str, qos: QosProfile, entity_id: int, urgent: bool = False):
        self.topic = topic
        self.urgent = urgent
        self.msgtype = msgtype
        self.key = keys.topic_key(bus.config.domain_id, topic, msgtype)
        self.qos = qos
        self.last_sent: SentSample | None = None
        self._seq = 0
        self._lock = threading.Lock()
        lv_key = bus._endpoint_token(EntityKind.PUBLISHER, entity_id, topic, msgtype, qos)
        self._gid = keys.entity_gid(lv_key)
        opts = dict(reliability=_reliability(qos), congestion_control=_congestion(qos))
        if urgent:  # module docstring
            opts.update(express=True, priority=zenoh.Priority.REAL_TIME)
        handles: list[Any] = []
        try:
            if qos.transient_local:
                miss = (zext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=HEARTBEAT_PERIOD_S)
                        if qos.reliability == keys.RELIABILITY_RELIABLE else None)
                self._pub = bus._declare(lambda s: zext.declare_advanced_publisher(
                    s, self.key, cache=zext.CacheConfig(max(1, qos.depth)), publisher_detection=True,
                    sample_miss_detection=miss, **opts), f"transient_local publisher on '{self.key}'")
                handles.append(self._pub)
                # The advanced publisher has no matching status: a plain publisher on the key (never
                # put on) reports whether subscribers exist.
                self._matcher = bus._declare(lambda s: s.declare_publisher(self.key, **opts), f"publisher on '{self.key}'")
                handles.append(self._matcher)
            else:
                self._pub = self._matcher = bus._declare(lambda s: s.declare_publisher(self.key, **opts),
                                                         f"publisher on '{self.key}'")
                handles.append(self._pub)
            token = bus._declare(lambda s: s.liveliness().declare_token(lv_key), f"liveliness token '{lv_key}'")
        except MapgError:
            for handle in handles:
                _undeclare(handle)
            raise
        super().__init__(bus, [token, *handles], lv_key)

    @property
    def gid(self) -> bytes:
        """The gid every attachment carries: rmw_zenoh's hash of this publisher's liveliness key."""
        return self._gid

    @property
    def sequence_number(self) -> int:
        """The sequence number of the last sample sent (0 before the first)."""
        return self._seq

    def has_subscribers(self) -> bool:
        """True once at least one matching subscriber is known to Zenoh."""
        return bool(self._matcher.matching_status.matching)

    def wait_for_subscribers(self, timeout_s: float = 5.0, settle_s: float = 0.05) -> bool:
        """Poll until a subscriber matches or `timeout_s` passes; returns whether one matched.

        Zenoh 1.10 reports a match a few ms before the route delivers (puts sent at once were
        lost in ~half of loopback trials), so the match must also hold for `settle_s`.
        """
        deadline = time.monotonic() + timeout_s
        matched_at: float | None = None
        while (now := time.monotonic()) < deadline:
            if not self.has_subscribers():
                matched_at = None
            elif matched_at is None:
                matched_at = now
            elif now - matched_at >= settle_s:
                return True
            time.sleep(0.005)
        return self.has_subscribers()

    def publish(self, msg: Any, stamp_ns: int | None = None) -> SentSample:
        """Serialize `msg` (a typestore dataclass) to CDR and publish it."""
        try:
            cdr = serialize(msg, self.msgtype)
        except Exception as exc:  # rosbags raises several types for a wrong message
            raise MapgError(f"cannot serialize a {type(msg).__name__} as {self.msgtype}: {exc}") from exc
        return self.publish_cdr(cdr, stamp_ns)

    def publish_cdr(self, cdr: bytes | bytearray | memoryview, stamp_ns: int | None = None) -> SentSample:
        """Publish already-serialized CDR (with its 4-byte header) without re-encoding.

        `stamp_ns` becomes the attachment's source timestamp (default: wall clock now).
        """
        if self.closed:
            raise MapgError(f"the publisher on '{self.topic}' is closed")
        with self._lock:
            self._seq += 1
            att = Attachment(self._seq, time.time_ns() if stamp_ns is None else int(stamp_ns), self._gid)
            try:
                payload, attachment = bytes(cdr), att.to_bytes()
                for _ in range(2 if self.urgent else 1):  # the copy right behind a stop: module docstring
                    self._pub.put(payload, attachment=attachment)
            except zenoh.ZError as exc:
                raise MapgError(f"publishing on '{self.topic}' failed: {exc}") from exc
            sent = SentSample(self.key, att, len(cdr))
            self.last_sent = sent
        self._bus._count("published")
        return sent
