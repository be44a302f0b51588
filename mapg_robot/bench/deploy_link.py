"""How fast the robot's and the edge's routers carry data again after an outage of the link (root only).

    with LinkPair(workdir, secure=False, router_args=[]) as lp:   # two hosts, the robot's link like Wi-Fi
        lp.recovery(5.0)      # {"robot_s": 0.42, "edge_s": 0.38, "routers": "reconnected", ...}

The split deployment's two routers without its nodes (bench/deploy.py runs them all): on the robot
`mapg bus router --listen tcp/0.0.0.0:7447` and a talker, a client of it, sending what the robot sends the
edge (a 30 Hz stream like /odom, a 10 Hz bulk stream like the scans and the camera, ~80 kB/s, and a keep-all
event stream, reliable + BLOCK like statuses and results, at `event_hz` (2 Hz)); on the edge its router connected to the
robot's and a talker sending the 30 Hz stream back (the mapping pose). `router_args` are passed to both
`mapg bus router`s (e.g. the link timing flags). A recovery is measured as the data sees it: seconds from the
link coming back to the first sample of the other side's 30 Hz stream younger than FRESH_S at each side
(`robot_s`: the edge's stream on the robot, `edge_s`: the robot's on the edge, `operator_s`: the robot's at the
operator's client; None when none within the deadline), and what the routers printed (the transport kept or lost and reconnected).

`edge_router=False`: the edge's talker is a client of the robot's router across the link (as the GT edge's
processes are). A third talker, `operator`, sits on the edge host as a client of the robot's router across the
link, a console's place, sending only 4 Hz pings and reading the robot's 30 Hz stream (`operator_s`: how soon a
client across the link has its session back; bus.lease_ms); `stop_latency(n)` has it publish n STOPs on /mapg/stop
and returns each one's seconds to the robot's talker (a stop topic: bus/endpoints.py sends it twice, express).

    python -m mapg_robot.bench.deploy_link talk ROLE   # a talker (JSON lines on stdout; ROLE robot | edge | operator)
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

from mapg_robot.bench.netns import WIFI, Lan, LinkShape
from mapg_robot.errors import MapgError

PORT, EDGE_PORT = 7447, 7448
#: a sample younger than this (s, by its send stamp) counts as "back": the control node's pose limit
FRESH_S = 0.3
#: per role: (topic, rate Hz, payload bytes, keep-all / BLOCK)
STREAMS = {"robot": [("/linktest/robot_stream", 30.0, 700, False), ("/linktest/robot_bulk", 10.0, 8000, False),
                     ("/linktest/robot_event", float(os.environ.get("LINKTEST_EVENT_HZ", "2")), 300, True)],
           "edge": [("/linktest/edge_stream", 30.0, 400, False), ("/linktest/edge_event", 2.0, 300, True)],
           # a console's place: a client of the robot's router across the link that sends little (its link pings)
           # besides the stops (`LinkPair.stop_latency`)
           "operator": [("/linktest/operator_ping", 4.0, 100, True)]}
MSGTYPE = "std_msgs/msg/String"
#: stops from the edge side's talker (a console's place: across the link) to the robot's
STOP_TOPIC = "/mapg/stop"
#: the presence token the edge's talker declares (bus/presence.py) and the robot's talker watches
PRESENCE_NODE = "edge_talker"


def talk(role: str) -> int:
    """A talker: publish `role`'s STREAMS, print {"ev": "rx", "t", "age_s"} for the other side's 30 Hz stream
    (the operator: the robot's) and {"ev": "stop", "id", "age_s"} for each STOP (robot); "stop ID" lines on stdin send one."""
    from mapg_robot.bus import Bus
    from mapg_robot.bus.keys import DEFAULT_QOS, EVENT_QOS
    from mapg_robot.config.app import load_config

    other = {"robot": "edge", "edge": "robot", "operator": "robot"}[role]
    bus = Bus(load_config(None).bus)
    lock = threading.Lock()

    def emit(**ev: Any) -> None:
        with lock:
            sys.stdout.write(json.dumps({"t": time.monotonic(), **ev}) + "\n")
            sys.stdout.flush()

    def on_rx(_cdr: bytes, info) -> None:
        age = None if info.attachment is None else (info.recv_time_ns - info.attachment.source_timestamp_ns) / 1e9
        emit(ev="rx", age_s=age)

    stops_seen: set[int] = set()

    def on_stop(cdr: bytes, info) -> None:  # the first copy of each stop, its age by the stamp it carries
        sid, sent_ns = struct.unpack_from("<qq", cdr, 4)
        if sid not in stops_seen:
            stops_seen.add(sid)
            emit(ev="stop", id=sid, age_s=(info.recv_time_ns - sent_ns) / 1e9)

    bus.subscribe_cdr(f"/linktest/{other}_stream", MSGTYPE, on_rx)
    _presence(bus, role, emit)
    for i in range(int(os.environ.get("LINKTEST_DECLS", "0"))):  # a node set's many declarations (re-sent on reconnecting)
        bus.subscribe_cdr(f"/linktest/{role}_decl_{i}", MSGTYPE, lambda _c, _i: None)
    if role == "robot":
        bus.subscribe_cdr(STOP_TOPIC, MSGTYPE, on_stop, EVENT_QOS)
    elif role == "operator":
        # a console reads the edge's keep-all results and statuses: the robot's router pushes them to it (BLOCK)
        bus.subscribe_cdr("/linktest/edge_event", MSGTYPE, lambda _c, _i: None, EVENT_QOS)
    pubs = [(bus.publisher(t, MSGTYPE, EVENT_QOS if block else DEFAULT_QOS), 1.0 / hz, bytes(4 + n), hz)
            for t, hz, n, block in STREAMS[role]]
    stop_pub = bus.publisher(STOP_TOPIC, MSGTYPE, EVENT_QOS)
    threading.Thread(target=_stops_from_stdin, args=(stop_pub,), daemon=True).start()
    emit(ev="ready")
    nxt = [time.monotonic()] * len(pubs)
    while True:
        now = time.monotonic()
        for i, (pub, period, payload, _hz) in enumerate(pubs):
            if now >= nxt[i]:
                try:
                    pub.publish_cdr(payload)
                except MapgError:
                    pass
                nxt[i] = max(nxt[i] + period, now)
        time.sleep(max(0.0, min(nxt) - time.monotonic()))


def _presence(bus, role: str, emit: Callable[..., None]) -> None:
    """The edge's talker says it is alive as a mapg node does (`edge_talker`); the robot's watches it as the
    control node watches its peers and prints {"ev": "presence", "name", "alive"} on every change."""
    from mapg_robot.bus.presence import PresenceWatch, declare_presence

    if role == "edge":
        declare_presence(bus, PRESENCE_NODE)
    elif role == "robot":  # `restored`: how many returns so far were the watch's re-query, not a PUT
        watch: list[PresenceWatch] = []
        watch.append(PresenceWatch(bus, lambda name, alive: emit(
            ev="presence", name=name, alive=alive, restored=watch[0].restored if watch else 0)))


def _stops_from_stdin(pub) -> None:
    """Each stdin line "stop ID" publishes one stop carrying ID and its send time (wall ns)."""
    for line in sys.stdin:
        parts = line.split()
        if len(parts) == 2 and parts[0] == "stop":
            pub.publish_cdr(bytes(4) + struct.pack("<qq", int(parts[1]), time.time_ns()))


class LinkPair:
    """The two hosts, their routers and talkers (module docstring); `close()` ends and removes all."""

    def __init__(self, workdir: str | Path, secure: bool = False, router_args: list[str] | None = None,
                 shape: LinkShape = WIFI, domain_id: int = 34, edge_router: bool = True,
                 env: dict[str, str] | None = None, event_hz: float = 2.0):
        from mapg_robot.bench.netns import netem_available, tun_available

        self.workdir, self.secure = Path(workdir), secure
        self.router_args = list(router_args or [])
        self.domain_id, self.edge_router = domain_id, edge_router
        self.extra_env = {"LINKTEST_EVENT_HZ": f"{event_hz:g}", **(env or {})}
        emulate = None if netem_available() or not tun_available() else "robot"
        self.lan = Lan(["robot", "edge"], emulate=emulate)
        self._logs: list[Any] = []
        self.rx: dict[str, list[tuple[float, float]]] = {"robot": [], "edge": [], "operator": []}
        self.stops: dict[int, float] = {}
        #: (t, alive) of the edge talker's presence as the robot's talker's PresenceWatch reported it
        self.presence: list[tuple[float, bool]] = []
        self.presence_restored = 0  # of its returns, those the watch's re-query made (a PUT was missed)
        self._cond = threading.Condition()
        try:
            self.shaping = self.lan.shape("robot", shape)
            self._start()
        except BaseException:
            self.close()
            raise

    def _env(self, role: str, connect: list[str]) -> dict[str, str]:
        env = dict(os.environ, MAPG_BUS__DOMAIN_ID=str(self.domain_id), MAPG_BUS__MODE="client",
                   MAPG_BUS__CONNECT=json.dumps(connect), MAPG_BUS__LISTEN="[]", PYTHONUNBUFFERED="1",
                   **self.extra_env)
        env.pop("MAPG_ROBOT", None)
        if self.secure:
            from mapg_robot.bench.deploy import secure_env

            env.update(secure_env(self.site, role))
        return env

    def _spawn(self, name: str, host: str, argv: list[str], env: dict[str, str], pipe: bool = False):
        out = subprocess.PIPE if pipe else open(self.workdir / f"{name}.log", "w")
        if not pipe:
            self._logs.append(out)
        return self.lan.spawn(host, [sys.executable, "-m", *argv], env, stdout=out,
                              stdin=subprocess.PIPE if pipe else None)

    def log(self, name: str) -> str:
        p = self.workdir / f"{name}.log"
        return p.read_text(errors="replace") if p.exists() else ""

    def _start(self) -> None:
        from mapg_robot.bus.certs import generate_site

        proto = "tls" if self.secure else "tcp"
        robot_ip = self.lan.ip["robot"]
        if self.secure:
            self.site = generate_site(self.workdir / "site", hosts=[robot_ip])
        self.routers = {
            "robot_router": self._spawn("robot_router", "robot", ["mapg_robot", "bus", "router", "--listen",
                                        f"{proto}/0.0.0.0:{PORT}", *self.router_args], self._env("robot", []))}
        if self.edge_router:
            self.routers["edge_router"] = self._spawn(
                "edge_router", "edge", ["mapg_robot", "bus", "router", "--listen", f"{proto}/127.0.0.1:{EDGE_PORT}",
                                        "--connect", f"{proto}/{robot_ip}:{PORT}", *self.router_args],
                self._env("node", []))
        self._wait(lambda: all("listening on" in self.log(n) for n in self.routers), "the routers")
        self.talkers = {}
        # without the edge's router the edge's talker is a client of the robot's across the link (as the
        # operator's console is, and the GT edge's processes)
        edge_ep = f"{proto}/127.0.0.1:{EDGE_PORT}" if self.edge_router else f"{proto}/{robot_ip}:{PORT}"
        for role, ep, cert in (("robot", f"{proto}/127.0.0.1:{PORT}", "robot"), ("edge", edge_ep, "node"),
                               ("operator", f"{proto}/{robot_ip}:{PORT}", "console")):
            p = self._spawn(f"{role}_talker", "robot" if role == "robot" else "edge",
                            ["mapg_robot.bench.deploy_link", "talk", role],
                            self._env(cert, [ep]), pipe=True)
            self.talkers[role] = p
            threading.Thread(target=self._read, args=(role, p), daemon=True).start()
        self._wait(lambda: all(self._fresh_after(r, 0.0) for r in self.rx) and self._alive(),
                   "the streams and the edge's presence across the link")

    def _alive(self) -> bool:
        return bool(self.presence) and self.presence[-1][1]

    def _read(self, role: str, p: subprocess.Popen) -> None:
        for line in p.stdout:
            try:
                ev = json.loads(line)
            except json.JSONDecodeError:
                continue
            if ev.get("ev") == "rx" and ev.get("age_s") is not None:
                with self._cond:
                    self.rx[role].append((ev["t"], ev["age_s"]))
                    self._cond.notify_all()
            elif ev.get("ev") == "presence" and ev.get("name") == PRESENCE_NODE:
                with self._cond:
                    self.presence.append((ev["t"], bool(ev["alive"])))
                    self.presence_restored = ev.get("restored", 0)
                    self._cond.notify_all()
            elif ev.get("ev") == "stop":
                with self._cond:
                    self.stops[ev["id"]] = ev["age_s"]
                    self._cond.notify_all()

    def _fresh_after(self, role: str, t: float) -> float | None:
        return next((ts for ts, age in self.rx[role] if ts > t and age <= FRESH_S), None)

    def _wait(self, pred, what: str, timeout_s: float = 120.0) -> None:
        end = time.monotonic() + timeout_s
        while not pred():
            for name, p in {**self.routers, **getattr(self, "talkers", {})}.items():
                if p.poll() is not None:
                    raise MapgError(f"{name} exited with code {p.returncode}: {self.log(name)[-400:]}")
            if time.monotonic() > end:
                raise MapgError(f"{what} did not come up within {timeout_s:g} s")
            time.sleep(0.05)

    def recovery(self, hold_s: float, timeout_s: float = 30.0, presence_s: float = 0.0) -> dict[str, Any]:
        """Cut the robot's link for `hold_s`, then wait (up to `timeout_s`) for fresh samples at both sides, and
        up to `presence_s` more for the edge's presence on the robot: `presence` is "kept" (never lost), seconds
        from the link coming back to its return, or None (still gone)."""
        from mapg_robot.bench.deploy_recovery import parse_links

        t_cut = time.monotonic()
        self.lan.outage("robot", True)
        time.sleep(hold_s)
        self.lan.outage("robot", False)
        back = time.monotonic()
        with self._cond:
            self._cond.wait_for(lambda: all(self._fresh_after(r, back) for r in self.rx), timeout_s)
            self._cond.wait_for(self._alive, presence_s)
        out: dict[str, Any] = {"hold_s": hold_s}
        changes = [(t, up) for t, up in self.presence if t > t_cut]
        back_at = next((t for t, up in changes if up), None) if self._alive() else None
        out["presence"] = "kept" if not changes else None if back_at is None else round(back_at - back, 3)
        out["presence_requeried"] = self.presence_restored
        for role in self.rx:
            t = self._fresh_after(role, back)
            out[f"{role}_s"] = None if t is None else round(t - back, 3)
        links = {n: [(t, up) for t, _z, up in parse_links(self.log(n)) if t > t_cut] for n in self.routers}
        lost = any(not up for ls in links.values() for _t, up in ls)
        up = [t for t, u in links.get("edge_router", []) if u]
        out["routers"] = "reconnected" if lost and up else "down" if lost else "kept"
        out["reconnect_s"] = round(up[0] - back, 3) if up else None
        return out

    def stop_latency(self, n: int, period_s: float = 0.2, timeout_s: float = 5.0) -> list[float | None]:
        """`n` stops from the operator's talker (on the edge host, a client of the robot's router across the link),
        one per `period_s`: each one's seconds to the robot's talker (None: not within `timeout_s`)."""
        t = self.talkers["operator"]
        base = len(self.stops) + 1_000_000 * (1 + len(self.stops) // 1_000_000)
        for i in range(n):
            t.stdin.write(f"stop {base + i}\n")
            t.stdin.flush()
            time.sleep(period_s)
        with self._cond:
            self._cond.wait_for(lambda: all(base + i in self.stops for i in range(n)), timeout_s)
            return [self.stops.get(base + i) for i in range(n)]

    def close(self) -> None:
        self.lan.close()
        for f in self._logs:
            f.close()

    def __enter__(self) -> LinkPair:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "talk" or sys.argv[2] not in STREAMS:
        sys.stderr.write("usage: python -m mapg_robot.bench.deploy_link talk robot|edge|operator\n")
        sys.exit(2)
    sys.exit(talk(sys.argv[2]))
