"""Hosts as Linux network namespaces on one bridged LAN, with shaped links and outages (root only).

    with Lan(["robot", "edge", "operator"]) as lan:      # namespaces mapg<pid><tag>-<host>, 10.77.0.<i>/24
        lan.shape("robot", WIFI)                          # tc on both ends of the robot's veth
        p = lan.spawn("robot", [sys.executable, "-m", "mapg_robot", "bus", "router", ...], env)
        lan.outage("robot", True); ...; lan.outage("robot", False)   # its packets vanish, carrier stays up
    # closed: processes ended (SIGTERM, then SIGKILL), namespaces deleted (their veths and bridge go with them)

Each host gets `eth0` (10.77.0.<i>) whose peer sits on the bridge `br0` of a namespace of its own, so
nothing is created in the caller's namespace. `shape()` uses `tc qdisc netem` (delay, jitter, loss,
rate) when the kernel has it; without the netem module only the rate is shaped (tbf) and
`Shaping.missing` says what could not be applied. `outage()` takes the host's port off the bridge:
packets are dropped like on a Wi-Fi link out of range (the interface stays up, TCP keeps retrying);
`outage(..., down=True)` drops the link instead (the sockets see it at once). Names carry the
creating process's pid; namespaces of dead creators are removed on the next `Lan()`.

`Lan(..., emulate=HOST)` is for kernels without netem (`netem_available()`): HOST gets a subnet of its
own (10.77.1.0/24) routed by the hub through a TUN device that bench/linkemu.py serves in userspace
(delay, jitter, loss, rate per direction; SIGUSR1/2 = outage on/off): real kernel packets and TCP, a
Python process deciding their fate. `emulate=[HOST, ...]` puts several hosts there (10.77.1.1, .2, ...: a
site's robots behind one access point): they share the emulator, so its rate and its outages are all of theirs.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mapg_robot.errors import MapgError

IP = "ip"
TC = "tc"
SUBNET = "10.77.0"
ROUTED = "10.77.1"
SHM = "/dev/shm"  # the emulated host's own subnet, routed through the hub
_NAME = re.compile(r"^mapg(\d+)[0-9a-f]{4}-")


@dataclass(frozen=True)
class LinkShape:
    """One direction of a link: delay (ms) +- jitter (ms), loss (%), rate (Mbit/s)."""

    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    loss_pct: float = 0.0
    rate_mbit: float = 0.0


#: A Wi-Fi-like link, per direction: 15 +- 5 ms each way (RTT 20-50 ms), 0.5 % loss each way (~1 % of
#: round trips), 20 Mbit/s.
WIFI = LinkShape(delay_ms=15.0, jitter_ms=5.0, loss_pct=0.5, rate_mbit=20.0)


@dataclass
class Shaping:
    """What `Lan.shape` could apply: qdisc kind and the parts that were left out (no netem module)."""

    qdisc: str
    applied: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    @property
    def note(self) -> str:
        if not self.missing:
            return f"shaped with {self.qdisc}: {', '.join(self.applied)}"
        return (f"tc netem is not available in this kernel: {', '.join(self.missing)} NOT applied"
                + (f"; {', '.join(self.applied)} shaped with {self.qdisc}" if self.applied else "; unshaped"))


def _run(*argv: str, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(list(argv), capture_output=True, text=True, timeout=30)
    if check and p.returncode != 0:
        raise MapgError(f"'{' '.join(argv)}' failed: {(p.stderr or p.stdout).strip().splitlines()[-1:]}")
    return p


try:  # loaded here, not in the forked child (no imports or locks between fork and exec)
    import ctypes

    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):
    _PRCTL = None


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the thread that started it dies (even by SIGKILL)."""
    if _PRCTL is not None:
        _PRCTL(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def netns_unavailable() -> str | None:
    """Why network namespaces cannot be made here (not root, no `ip`, not permitted), or None."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    name = f"mapg{os.getpid()}{secrets.token_hex(2)}-probe"
    try:
        p = _run(IP, "netns", "add", name, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"the ip command (iproute2) cannot run: {exc}"
    if p.returncode != 0:
        return f"ip netns add is not permitted here: {p.stderr.strip()}"
    _run(IP, "netns", "del", name, check=False)
    return None


def netem_available() -> bool:
    """True when `tc qdisc ... netem` works in this kernel (tried on the loopback of a scratch namespace)."""
    name = f"mapg{os.getpid()}{secrets.token_hex(2)}-netem"
    if _run(IP, "netns", "add", name, check=False).returncode != 0:
        return False
    try:
        return _run(TC, "-n", name, "qdisc", "add", "dev", "lo", "root", "netem", "delay", "1ms",
                    check=False).returncode == 0
    finally:
        _run(IP, "netns", "del", name, check=False)


def tun_available() -> bool:
    """True when /dev/net/tun exists (the userspace emulator's device)."""
    return os.path.exists("/dev/net/tun")


def remove_stale() -> int:
    """Delete namespaces made by `Lan` in processes that are gone; how many."""
    p = _run(IP, "netns", "list", check=False)
    n = 0
    for line in p.stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        m = _NAME.match(name)
        if m and not Path(f"/proc/{m.group(1)}").exists():
            for pid in _run(IP, "netns", "pids", name, check=False).stdout.split():  # orphans of a killed run
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _run(IP, "netns", "del", name, check=False)
            n += 1
    if os.path.isdir(SHM):
        for name in os.listdir(SHM):  # the hosts' /dev/shm directories of dead creators
            m = _NAME.match(name)
            if m and not Path(f"/proc/{m.group(1)}").exists():
                shutil.rmtree(os.path.join(SHM, name), ignore_errors=True)
    return n


class Lan:
    """Hosts (network namespaces) on one bridge; see the module docstring."""

    def __init__(self, hosts: list[str], subnet: str = SUBNET, emulate: str | list[str] | None = None,
                 sysctls: dict[str, str] | None = None):
        reason = netns_unavailable()
        if reason:
            raise MapgError(reason)
        remove_stale()
        self.tag = f"mapg{os.getpid()}{secrets.token_hex(2)}"
        self.hub = f"{self.tag}-lan"
        self.hosts = list(hosts)
        self.ip = {h: f"{subnet}.{i + 1}" for i, h in enumerate(hosts)}
        #: the hosts behind the link emulator (bench/linkemu.py), each on the routed subnet
        self.emulated_hosts = [] if emulate is None else [emulate] if isinstance(emulate, str) else list(emulate)
        self.emulated = self.emulated_hosts[0] if self.emulated_hosts else None
        self.routed_subnet = ROUTED
        self._emu: subprocess.Popen | None = None
        for k, h in enumerate(self.emulated_hosts):
            self.ip[h] = f"{ROUTED}.{k + 1}"
        self.ns = {h: f"{self.tag}-{h}" for h in hosts}
        # each host its own /dev/shm (a directory bound over it in the host's processes): Zenoh hands large
        # payloads over in shared memory when both ends can open its segments, which namespaces of one
        # kernel could, and only descriptors would cross the shaped link; hosts share no memory
        self.shm = {h: f"{SHM}/{self.tag}-{h}" for h in hosts} if os.path.isdir(SHM) else {}
        self._procs: list[subprocess.Popen] = []
        #: kernel settings of every host's namespace (per-namespace ones, e.g. net.ipv4.tcp_retries2)
        self.sysctls = dict(sysctls or {})
        self._made: list[str] = []
        self._made_shm: list[str] = []
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    def _port(self, host: str) -> str:
        return f"p{self.hosts.index(host)}"

    def _build(self) -> None:
        for d in self.shm.values():
            os.makedirs(d, exist_ok=True)
            os.chmod(d, 0o1777)
            self._made_shm.append(d)
        for ns in (self.hub, *self.ns.values()):
            _run(IP, "netns", "add", ns)
            self._made.append(ns)
            _run(IP, "-n", ns, "link", "set", "lo", "up")
        _run(IP, "-n", self.hub, "link", "add", "br0", "type", "bridge")
        _run(IP, "-n", self.hub, "link", "set", "br0", "up")
        for h in self.hosts:
            ns, port = self.ns[h], self._port(h)
            _run(IP, "-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", port, "netns", self.hub)
            _run(IP, "-n", ns, "addr", "add", f"{self.ip[h]}/24", "dev", "eth0")
            _run(IP, "-n", ns, "link", "set", "eth0", "up")
            for key, value in self.sysctls.items():
                _run(IP, "netns", "exec", ns, "sysctl", "-qw", f"{key}={value}")
            if h in self.emulated_hosts:  # the hub is each one's gateway (.254 on every port, a host route back)
                _run(IP, "-n", ns, "route", "add", "default", "via", f"{ROUTED}.254")
                _run(IP, "-n", self.hub, "addr", "add", f"{ROUTED}.254/32", "dev", port)
                _run(IP, "-n", self.hub, "link", "set", port, "up")
                _run(IP, "-n", self.hub, "route", "add", f"{self.ip[h]}/32", "dev", port)
            else:
                _run(IP, "-n", self.hub, "link", "set", port, "master", "br0", "up")
        if self.emulated is not None:
            self._route_through_tun()

    def _route_through_tun(self) -> None:
        """The emulated hosts' links routed through tun0 in the hub, both ways (bench/linkemu.py reads it)."""
        hub, ports = self.hub, [self._port(h) for h in self.emulated_hosts]
        _run(IP, "-n", hub, "addr", "add", f"{self._gw}/24", "dev", "br0")
        for h in self.hosts:
            if h not in self.emulated_hosts:
                _run(IP, "-n", self.ns[h], "route", "add", f"{ROUTED}.0/24", "via", self._gw)
        _run(IP, "-n", hub, "tuntap", "add", "dev", "tun0", "mode", "tun")
        _run(IP, "-n", hub, "link", "set", "tun0", "up")
        for key in ("net.ipv4.ip_forward=1", "net.ipv4.conf.all.rp_filter=0", "net.ipv4.conf.default.rp_filter=0",
                    "net.ipv4.conf.tun0.rp_filter=0", *(f"net.ipv4.conf.{p}.rp_filter=0" for p in ports),
                    "net.ipv4.conf.br0.rp_filter=0", "net.ipv4.conf.all.send_redirects=0"):
            _run(IP, "netns", "exec", hub, "sysctl", "-qw", key)
        for port in ports:
            _run(IP, "-n", hub, "rule", "add", "iif", port, "lookup", "100")
        _run(IP, "-n", hub, "rule", "add", "iif", "br0", "to", f"{ROUTED}.0/24", "lookup", "100")
        _run(IP, "-n", hub, "route", "add", "default", "dev", "tun0", "table", "100")
        self._start_emulator(LinkShape())

    @property
    def _gw(self) -> str:
        other = next(h for h in self.hosts if h not in self.emulated_hosts)
        return f"{self.ip[other].rsplit('.', 1)[0]}.254"

    def _start_emulator(self, shape: LinkShape) -> None:
        import sys

        if self._emu is not None and self._emu.poll() is None:
            self._emu.terminate()
            self._emu.wait(10)
        args = [str(v) for v in (shape.delay_ms, shape.jitter_ms, shape.loss_pct, shape.rate_mbit)]
        self._emu = self.spawn("lan", [sys.executable, "-m", "mapg_robot.bench.linkemu", "tun0", f"{ROUTED}.0/24",
                                       *args], stdout=subprocess.PIPE)
        if self._emu.stdout.readline().strip() != "ready":
            raise MapgError("the link emulator (bench/linkemu.py) did not start")

    # -- processes -------------------------------------------------------------------------------
    def argv(self, host: str, argv: list[str]) -> list[str]:
        """`argv` run inside `host` (ip netns exec execs it, with the host's /dev/shm bound in the mount
        namespace ip netns exec makes: the pid is the program's)."""
        if host in self.shm:
            return [IP, "netns", "exec", self.ns[host], "sh", "-c", 'mount --bind "$0" /dev/shm && exec "$@"',
                    self.shm[host], *argv]
        return [IP, "netns", "exec", self.ns[host], *argv]

    def spawn(self, host: str, argv: list[str], env: dict[str, str] | None = None, stdout: IO | int | None = None,
              stdin: int | None = None, text: bool = True) -> subprocess.Popen:
        """Start `argv` in `host`; ended by `close()` (or by the caller)."""
        full = self.argv(host, argv) if host != "lan" else [IP, "netns", "exec", self.hub, *argv]
        p = subprocess.Popen(full, env=env, stdout=stdout, stderr=subprocess.STDOUT if stdout is not None else None,
                             stdin=stdin, text=text, start_new_session=True, preexec_fn=_die_with_parent)
        self._procs.append(p)
        return p

    def run(self, host: str, argv: list[str], timeout_s: float = 30.0) -> subprocess.CompletedProcess:
        return subprocess.run(self.argv(host, argv), capture_output=True, text=True, timeout=timeout_s)

    # -- links -----------------------------------------------------------------------------------
    def _qdisc(self, host: str) -> list[tuple[str, str]]:
        """(namespace, device) of both ends of the host's link: its eth0 and its port on the bridge."""
        return [(self.ns[host], "eth0"), (self.hub, self._port(host))]

    def shape(self, host: str, shape: LinkShape) -> Shaping:
        """Shape both directions of `host`'s link (each end's egress) with `shape`; what could be applied."""
        netem = ["netem"]
        parts = []
        if shape.delay_ms > 0:
            netem += ["delay", f"{shape.delay_ms}ms"] + ([f"{shape.jitter_ms}ms", "distribution", "normal"]
                                                         if shape.jitter_ms > 0 else [])
            parts.append(f"delay {shape.delay_ms:g} ms +- {shape.jitter_ms:g} ms")
        if shape.loss_pct > 0:
            netem += ["loss", f"{shape.loss_pct}%"]
            parts.append(f"loss {shape.loss_pct:g} %")
        if shape.rate_mbit > 0:
            netem += ["rate", f"{shape.rate_mbit}mbit"]
        rate = [f"rate {shape.rate_mbit:g} Mbit/s"] if shape.rate_mbit > 0 else []
        if host in self.emulated_hosts:  # one emulator for them all: the shape is every emulated host's
            self._start_emulator(shape)
            return Shaping("linkemu (userspace, bench/linkemu.py)", parts + rate)
        self.unshape(host)
        ends = self._qdisc(host)
        if _run(TC, "-n", ends[0][0], "qdisc", "add", "dev", ends[0][1], "root", *netem, check=False).returncode == 0:
            _run(TC, "-n", ends[1][0], "qdisc", "add", "dev", ends[1][1], "root", *netem)
            return Shaping("netem", parts + rate)
        if not rate:
            return Shaping("none", [], parts)
        burst = max(32_000, int(shape.rate_mbit * 1e6 / 8 / 100))  # >= 10 ms of traffic
        for ns, dev in ends:
            _run(TC, "-n", ns, "qdisc", "add", "dev", dev, "root", "tbf", "rate", f"{shape.rate_mbit}mbit",
                 "burst", str(burst), "latency", "100ms")
        return Shaping("tbf", rate, parts)

    def unshape(self, host: str) -> None:
        for ns, dev in self._qdisc(host):
            _run(TC, "-n", ns, "qdisc", "del", "dev", dev, "root", check=False)

    def outage(self, host: str, on: bool, down: bool = False) -> None:
        """Cut (`on`) or restore `host`'s link: off the bridge (packets vanish), or the link down (`down`). An
        emulated host's outage is the emulator's: every emulated host's link is cut (one access point)."""
        port = self._port(host)
        if host in self.emulated_hosts and not down:
            self._emu.send_signal(signal.SIGUSR1 if on else signal.SIGUSR2)
            return
        if down:
            _run(IP, "-n", self.hub, "link", "set", port, "down" if on else "up")
        else:
            _run(IP, "-n", self.hub, "link", "set", port, "nomaster" if on else "master", *([] if on else ["br0"]))

    # -- teardown --------------------------------------------------------------------------------
    def end_processes(self, timeout_s: float = 10.0) -> None:
        """SIGTERM every process (SIGKILL after `timeout_s`), the link emulator last: a Zenoh session closing
        across the emulated link says goodbye over it, and with the emulator gone first its packets vanished
        and the edge's router waited out Zenoh's close timeout ("close operation timed out")."""
        procs = [p for p in self._procs if p is not self._emu]
        self._end(procs, timeout_s)
        if self._emu is not None:
            self._end([self._emu], timeout_s)

    @staticmethod
    def _end(procs: list[subprocess.Popen], timeout_s: float) -> None:
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in procs:
            try:
                p.wait(timeout_s)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(5.0)

    def close(self) -> None:
        self.end_processes()
        for ns in reversed(self._made):
            _run(IP, "netns", "del", ns, check=False)
        self._made.clear()
        for d in self._made_shm:
            shutil.rmtree(d, ignore_errors=True)
        self._made_shm.clear()

    def __enter__(self) -> Lan:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
