"""The bus side: `inspect_bus` builds the same `LogSensors` as `inspect_log` from the publishers the
bus advertises (rmw_zenoh liveliness tokens) and the first samples of each candidate topic, within a
bounded wait; `configure_live` is what the live mapping node calls once at start-up."""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from mapg_robot.errors import MapgError
from mapg_robot.mapping.autoconfig.choose import choose_sensors
from mapg_robot.mapping.autoconfig.overrides import configured_inputs
from mapg_robot.mapping.autoconfig.samples import _Collector, _is_static_tf
from mapg_robot.mapping.autoconfig.sensors import RANGE_TYPES, LogSensors

log = logging.getLogger(__name__)


class _Advertised:
    """Publishers announced on the bus (rmw_zenoh liveliness tokens, kind MP): topic -> type."""

    def __init__(self, bus):
        from mapg_robot.bus.keys import ADMIN_SPACE

        self._lock = threading.Lock()
        self._by_key: dict[str, tuple[str, str]] = {}
        self._zid = bus.zid
        self._ns = bus.config.namespace.rstrip("/")  # a robot's namespace: only its topics, named as in its config
        expr = f"{ADMIN_SPACE}/{bus.config.domain_id}/**"
        self._sub = bus._declare(lambda s: s.liveliness().declare_subscriber(expr, self._on_sample, history=True),
                                 f"liveliness subscriber on '{expr}'")

    def _on_sample(self, sample) -> None:
        import zenoh

        from mapg_robot.bus.keys import EntityKind, parse_liveliness_key

        key = str(sample.key_expr)
        try:
            info = parse_liveliness_key(key)
        except MapgError:
            return
        if info.kind is not EntityKind.PUBLISHER or info.topic is None or info.zid == self._zid:
            return
        if self._ns and not info.topic.startswith(self._ns + "/"):
            return  # another robot's (bus/namespace.py)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._by_key[key] = (info.topic[len(self._ns):], info.msgtype or "")
            else:
                self._by_key.pop(key, None)

    def topics(self) -> dict[str, str]:
        with self._lock:
            out: dict[str, str] = {}
            for topic, msgtype in self._by_key.values():
                out.setdefault(topic, msgtype)
            return out

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception as exc:  # the session may be closing
            log.debug("liveliness subscriber not undeclared: %s", exc)


def inspect_bus(bus, cfg: Any = None, wait_s: float = 3.0, settle_s: float = 0.5, max_samples: int = 5) -> LogSensors:
    """The sensors on the bus: the advertised publishers, then the first `max_samples` samples of each
    candidate topic. Waits at most `wait_s` for publishers (less once the configured front end's
    topics are all advertised, or `settle_s` after a range sensor appeared) and at most `wait_s`
    more for samples. /tf_static heard here is kept (`tf_static`): this bus has no transient-local
    cache, so the node itself may never hear it again."""
    from mapg_robot.msgs.typestore import msg_class

    start = time.monotonic()
    adv = _Advertised(bus)
    try:
        need = configured_inputs(cfg) if cfg is not None else []
        first_sensor = None
        while time.monotonic() - start < wait_s:
            tops = adv.topics()
            if need and all(tops.get(t) == ty for t, ty in need):
                break
            if any(ty in RANGE_TYPES for ty in tops.values()):
                first_sensor = first_sensor or time.monotonic()
                if time.monotonic() - first_sensor >= settle_s:
                    break
            time.sleep(0.02)
        topics = adv.topics()
    finally:
        adv.close()
    collector = _Collector(topics, None, scale=max_samples / 20.0)
    if not collector.limit or (need and all(topics.get(t) == ty for t, ty in need)):
        return collector.build("bus", None)
    lock = threading.Lock()
    raw: dict[str, list[bytes]] = {t: [] for t in collector.limit}

    def on_cdr(topic: str):
        def cb(cdr: bytes, _info) -> None:
            with lock:
                if len(raw[topic]) < collector.limit[topic]:
                    raw[topic].append(bytes(cdr))
        return cb

    subs = []
    try:
        for topic in collector.limit:
            try:
                msg_class(topics[topic])
            except MapgError:
                continue  # a type this stack cannot decode
            subs.append(bus.subscribe_cdr(topic, topics[topic], on_cdr(topic)))
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            with lock:
                full = all(len(raw[t]) >= n for t, n in collector.limit.items() if not _is_static_tf(t))
            if full:
                break
            time.sleep(0.02)
    finally:
        for sub in subs:
            sub.close()
    with lock:
        got = {t: list(v) for t, v in raw.items()}
    for topic, samples in got.items():
        for cdr in samples:
            collector.add_cdr(topic, cdr, topics[topic])
    return collector.build("bus", None)


def configure_live(cfg: Any, bus, calibration: Any = None, wait_s: float = 3.0):
    """What the live mapping node calls once at start-up: (cfg, Mapper or None, SensorChoice or None).

    The Mapper is new only when the choice changed the config (or added mounts); None = keep the
    node's own. Never raises: with nothing usable on the bus the configured stack is kept and the
    reason logged (sensors may still come up). The one summary line is logged (WARNING when the
    config changed, INFO when kept)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.mapping.pipeline import Mapper

    try:
        sensors = inspect_bus(bus, cfg, wait_s)
    except MapgError as exc:
        log.warning("auto: could not list the bus's topics (%s); the configured sensors are kept", exc)
        return cfg, None, None
    if not sensors.topics:
        log.warning("auto: nothing is advertised on the bus within %.1f s; the configured %s inputs %s are kept",
                    wait_s, cfg.mapping.odom.frontend, ", ".join(t for t, _ in configured_inputs(cfg)))
        return cfg, None, None
    try:
        calib = calibration if calibration is not None else load_calibration(cfg.robot.id)
        choice = choose_sensors(sensors, cfg, calibration=calib)
        if sensors.tf_static:
            choice.heard_mounts = dict(sensors.tf_static)
        if choice.kept and not choice.heard_mounts:
            log.info("%s", choice.summary)
            return cfg, None, choice
        mapper = Mapper(choice.config, choice.calibration(calib))
    except MapgError as exc:
        log.warning("auto: %s; the configured sensors are kept", exc)
        return cfg, None, None
    (log.info if choice.kept else log.warning)("%s", choice.summary)
    for note in choice.notes:
        log.info("auto: %s", note)
    return choice.config, mapper, choice
