"""Bandwidth budget of the robot -> edge link (issue 17 item 2): bytes/s per topic raw vs compressed, and the
mapping quality with compressed inputs.

    report = run_bench(Path("logs/default.mcap"), modes=default_modes(), rate=2.0)

The link (`link_run`), per mode, all real Zenoh sessions on loopback:

    replay (client) --+                                                  +-- meter (client): the edge's subscriptions
    compress (client) +-- robot router ==TCP relay (counts bytes)== edge router --+-- republish (client)

The log is replayed with `mapg replay`'s function into the robot's router; the edge router connects to it
through a TCP relay that counts every byte each way (Zenoh framing included): the link. On the edge a meter
subscribes to what the edge's mapping node reads (`nodes.mapping_node.input_topics`): in `raw` mode the raw
camera topics, compressed the image_transport topics the republisher reads, whose raw output stays on the
edge router (counted apart, not on the link). Per topic: messages and payload bytes (CDR) per second of log
time; the link total from the relay.

Mapping quality (bench/bandwidth_quality.py): the log mapped offline with each mode's camera frames through the
nodes' codec and decimation, and with `live` the live mapping node on the edge router during the run.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mapg_robot.bench.bandwidth_config import edge_config, with_compress
from mapg_robot.errors import MapgError

Progress = Callable[[str], None]


def default_modes(decimate: dict[str, int] | None = None) -> dict[str, dict | None]:
    """name -> compress config overrides (None = raw): raw, compressed, and compressed + decimated if given."""
    modes: dict[str, dict | None] = {"raw": None, "compressed": {}}
    if decimate:
        modes["compressed+decimated"] = {"decimate": dict(decimate)}
    return modes


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ByteRelay:
    """A TCP relay 127.0.0.1:`port` -> 127.0.0.1:`target` counting the bytes of each direction."""

    def __init__(self, target: int):
        self.target = target
        self.up = self.down = 0  # up: client -> target (edge -> robot); down: target -> client
        self._lock = threading.Lock()
        self._srv = socket.create_server(("127.0.0.1", 0))
        self.port = self._srv.getsockname()[1]
        self._socks: list[socket.socket] = []
        self._closed = False
        threading.Thread(target=self._accept, name="relay-accept", daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                a, _ = self._srv.accept()
                b = socket.create_connection(("127.0.0.1", self.target))
            except OSError:
                return
            self._socks += [a, b]
            threading.Thread(target=self._pump, args=(a, b, "up"), daemon=True).start()
            threading.Thread(target=self._pump, args=(b, a, "down"), daemon=True).start()

    def _pump(self, src: socket.socket, dst: socket.socket, way: str) -> None:
        try:
            while chunk := src.recv(1 << 16):
                with self._lock:
                    setattr(self, way, getattr(self, way) + len(chunk))
                dst.sendall(chunk)
        except OSError:
            pass
        for s in (src, dst):
            try:
                s.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass

    def counts(self) -> tuple[int, int]:
        with self._lock:
            return self.up, self.down

    def close(self) -> None:
        self._closed = True
        for s in [self._srv, *self._socks]:
            try:
                s.close()
            except OSError:
                pass


def link_run(log: Path, cfg, compressed: bool, rate: float = 2.0, duration_s: float | None = None,
             settle_s: float = 30.0, progress: Progress | None = None, name: str | None = None,
             edge_node: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """Replay `log` across the relayed router pair (module docstring); per-topic and link bytes per log second.
    `edge_node(bus_config)` builds one more node on the edge router (the live mapping node): it runs through the
    replay, the run waits until it has taken every input, and it comes back closed as `result["edge_node"]`."""
    from mapg_robot.bus.router import Router
    from mapg_robot.bus.session import Bus
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.logio.replay import replay
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.nodes.compress_node import CompressNode, RepublishNode, edge_streams
    from mapg_robot.nodes.mapping_topics import input_topics

    ecfg = edge_config(cfg) if compressed else cfg
    wanted = input_topics(ecfg, Mapper(ecfg, load_calibration(ecfg.robot.id)))
    streams = edge_streams(cfg) if compressed else []
    local = {s.target for s in streams}  # the republisher's raw output: on the edge router only
    link_topics = {t: m for t, m in wanted.items() if t not in local}
    link_topics.update({s.source: s.in_type for s in streams})
    dom = cfg.bus.domain_id
    base = dict(multicast_scouting=False, domain_id=dom)
    robot_port, edge_port = _free_port(), _free_port()
    closers: list[Callable[[], None]] = []
    counts: dict[str, list[int]] = {t: [0, 0] for t in [*link_topics, *local]}
    lock = threading.Lock()

    def client(name: str, port: int) -> BusConfig:
        return BusConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"], node_name=name, **base)

    def count(topic: str, cdr: bytes) -> None:
        with lock:
            c = counts[topic]
            c[0] += 1
            c[1] += len(cdr)

    try:
        robot_router = Router(BusConfig(listen=[f"tcp/127.0.0.1:{robot_port}"], **base))
        closers.append(robot_router.close)
        relay = ByteRelay(robot_port)
        closers.append(relay.close)
        edge_router = _edge_router(BusConfig(listen=[f"tcp/127.0.0.1:{edge_port}"],
                                             connect=[f"tcp/127.0.0.1:{relay.port}"], **base))
        closers.append(edge_router.close)
        nodes = []
        if compressed:
            rcfg = cfg.model_copy(update={"bus": client("compress", robot_port)})
            nodes = [CompressNode(rcfg), RepublishNode(cfg.model_copy(update={"bus": client("republish", edge_port)}))]
            for n in nodes:
                closers.append(n.close)
                n.start()
        extra = None
        if edge_node is not None:
            extra = edge_node(client("mapping", edge_port))
            closers.append(extra.close)
            extra.start()
        meter = Bus(client("meter", edge_port))
        closers.append(meter.close)
        for topic, msgtype in link_topics.items():
            if msgtype is None:
                meter.subscribe_any(f"{topic.strip('/')}/*/*", lambda k, info, t=topic: count(t, info.cdr))
            else:
                meter.subscribe_cdr(topic, msgtype, lambda cdr, info, t=topic: count(t, cdr))
        for s in streams:
            if s.out_type is not None:
                meter.subscribe_cdr(s.target, s.out_type, lambda cdr, info, t=s.target: count(t, cdr))
        player = Bus(client("replay", robot_port))
        closers.append(player.close)
        _wait_for_routes(player, nodes, link_topics, local)
        if progress:
            progress(f"{name or ('compressed' if compressed else 'raw')}: replaying {log.name} at {rate:g}x")
        t_end = None if duration_s is None else time.monotonic() + duration_s / rate
        up0, down0 = relay.counts()
        stats = replay(log, player, rate=rate, clock_hz=None,
                       should_stop=(lambda: False) if t_end is None else (lambda: time.monotonic() >= t_end))
        expect = {t: n for t, n in stats.per_topic.items() if t in link_topics}
        settled = _settle(lambda: _done(counts, lock, expect, nodes), settle_s)
        up, down = relay.counts()
        if extra is not None:
            settled = _settle(_drained(extra), settle_s) and settled
    finally:
        for close in reversed(closers):
            try:
                close()
            except Exception:  # noqa: BLE001 - tearing down a bench: the numbers are taken
                pass
    span = stats.log_span_s or 1e-9
    topics = {t: {"messages": counts[t][0], "bytes": counts[t][1], "bytes_per_s": counts[t][1] / span,
                  "hz": counts[t][0] / span, "on_link": t in link_topics,
                  "sent": stats.per_topic.get(t)} for t in counts}
    node_values = {n.name: n.status().values for n in nodes}
    return {"mode": name or ("compressed" if compressed else "raw"), "log": str(log), "rate": rate, "log_span_s": span,
            "wall_s": stats.wall_s, "settled": settled, "topics": topics,
            "link_down_bytes_per_s": (down - down0) / span, "link_up_bytes_per_s": (up - up0) / span,
            "payload_bytes_per_s": sum(v["bytes_per_s"] for v in topics.values() if v["on_link"]),
            "nodes": node_values, "edge_node": extra}


def _edge_router(bus):
    """The edge's router session, without Zenoh's shared memory: on one machine two routers would hand large
    payloads over in shared memory and send only descriptors through the relay; hosts across a link cannot."""
    import zenoh

    from mapg_robot.bus.router import router_config
    from mapg_robot.bus.zconfig import zenoh_config

    zc = zenoh_config(router_config(bus))
    zc.insert_json5("transport/shared_memory/enabled", "false")
    return zenoh.open(zc)


def _wait_for_routes(player, nodes, link_topics: dict, local: set, timeout_s: float = 20.0) -> None:
    """Until the subscriptions the run depends on are known where the data starts (else frames are lost)."""
    produced = {s.target for n in nodes for s in n.streams}
    needs = {t: m for t, m in link_topics.items() if m is not None and t not in produced}
    needs.update({s.source: s.in_type for n in nodes for s in n.streams if s.in_type and s.source not in produced})
    for t, m in needs.items():
        if not player.publisher(t, m).wait_for_subscribers(timeout_s):
            raise MapgError(f"the subscription to {t} did not reach the robot's router within {timeout_s:g} s")
    for n in nodes:
        for s in n.streams:
            if s.publisher is not None and not s.publisher.wait_for_subscribers(timeout_s):
                raise MapgError(f"nobody subscribed to {s.target} within {timeout_s:g} s")


def _done(counts, lock, expect: dict[str, int], nodes) -> bool:
    with lock:
        raw_in = all(counts[t][0] >= n for t, n in expect.items())
    link_in = all(len(n.queue) == 0 for n in nodes) and all(
        counts.get(s.target, [0])[0] >= s.sent for n in nodes for s in n.streams if s.target in counts)
    return raw_in and link_in


def _drained(node, quiet_s: float = 2.0) -> Callable[[], bool]:
    """A predicate: `node`'s input queue is empty and it has processed nothing new for `quiet_s`."""
    last = {"n": -1, "t": time.monotonic()}

    def pred() -> bool:
        n = node.processed
        if n != last["n"] or len(node.queue):
            last.update(n=n, t=time.monotonic())
            return False
        return time.monotonic() - last["t"] >= quiet_s

    return pred


def _settle(pred: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def run_bench(log: Path, cfg=None, modes: dict[str, dict | None] | None = None, rate: float = 2.0,
              duration_s: float | None = None, quality: bool = True, live: bool = False,
              progress: Progress | None = None) -> dict[str, Any]:
    """Every mode's link run and (with `quality`) mapping quality offline; with `live`, also the live mapping
    node's on the edge during the run (bench/bandwidth_quality.py). `cfg` defaults to the default config."""
    import os

    from mapg_robot.bench.bandwidth_quality import live_mapping_node, live_quality, map_quality
    from mapg_robot.config.app import load_config

    if not Path(log).is_file():
        raise MapgError(f"log {log} does not exist")
    base = cfg if cfg is not None else load_config(None)
    out: dict[str, Any] = {"log": str(log), "rate": rate, "modes": {}, "load_average": list(os.getloadavg()),
                           "cpus": os.cpu_count()}
    for name, overrides in (modes or default_modes()).items():
        mcfg = with_compress(base, overrides)
        compressed = overrides is not None
        factory = live_mapping_node(mcfg, compressed) if live else None
        run = link_run(Path(log), mcfg, compressed, rate, duration_s, progress=progress, name=name, edge_node=factory)
        node = run.pop("edge_node")
        if node is not None:
            run["live_quality"] = live_quality(node, Path(log))
        if quality:
            if progress:
                progress(f"{name}: mapping {Path(log).name} offline with the edge's inputs")
            run["quality"] = map_quality(Path(log), mcfg, compressed, duration_s)
        run["compress"] = mcfg.compress.model_dump() if compressed else None
        out["modes"][name] = run
    return out
