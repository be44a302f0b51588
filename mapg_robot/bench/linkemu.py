"""A userspace netem for kernels without sch_netem: one routed link's packets through a TUN device.

    python -m mapg_robot.bench.linkemu TUN SUBNET DELAY_MS JITTER_MS LOSS_PCT RATE_MBIT

bench/netns.py routes both directions of the emulated host's link through TUN (policy routing in the
hub namespace); this process reads each IP packet, drops it with LOSS_PCT % (each direction), holds it
DELAY_MS +- JITTER_MS (normal, clipped at 0) after it has been serialised at RATE_MBIT Mbit/s (a queue
per direction, first in first out: no reordering) and writes it back, where the kernel routes it on.
Packets to SUBNET are "down" (to the host), the others "up". SIGUSR1 starts an outage (every packet
dropped, as out of Wi-Fi range), SIGUSR2 ends it. Prints "ready" once the TUN is attached; on SIGTERM
prints one JSON line of counters and exits.
"""

from __future__ import annotations

import fcntl
import heapq
import ipaddress
import json
import os
import random
import signal
import struct
import sys
import threading
import time

TUNSETIFF = 0x400454CA
IFF_TUN, IFF_NO_PI = 0x0001, 0x1000


def open_tun(name: str) -> int:
    fd = os.open("/dev/net/tun", os.O_RDWR)
    fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    return fd


class Emulator:
    def __init__(self, fd: int, subnet: str, delay_ms: float, jitter_ms: float, loss_pct: float, rate_mbit: float):
        self.fd = fd
        self.net = ipaddress.ip_network(subnet)
        self.delay, self.jitter = delay_ms / 1e3, jitter_ms / 1e3
        self.loss, self.rate = loss_pct / 100.0, rate_mbit * 1e6
        self.outage = False
        self.rng = random.Random(17)
        self.heap: list[tuple[float, int, bytes]] = []
        self.cond = threading.Condition()
        self.free = {"up": 0.0, "down": 0.0}  # when each direction's transmitter is free
        self.last = {"up": 0.0, "down": 0.0}  # last departure per direction (FIFO)
        self.counts = {"passed": 0, "lost": 0, "outage_dropped": 0, "bytes": 0}
        self._seq = 0

    def _direction(self, pkt: bytes) -> str:
        if len(pkt) >= 20 and pkt[0] >> 4 == 4 and ipaddress.ip_address(pkt[16:20]) in self.net:
            return "down"
        return "up"

    def on_packet(self, pkt: bytes) -> None:
        now = time.monotonic()
        if self.outage:
            self.counts["outage_dropped"] += 1
            return
        if self.loss > 0 and self.rng.random() < self.loss:
            self.counts["lost"] += 1
            return
        d = self._direction(pkt)
        if self.rate > 0:
            self.free[d] = max(self.free[d], now) + len(pkt) * 8 / self.rate
            sent = self.free[d]
        else:
            sent = now
        due = max(sent + max(0.0, self.rng.gauss(self.delay, self.jitter)), self.last[d])
        self.last[d] = due
        with self.cond:
            self._seq += 1
            heapq.heappush(self.heap, (due, self._seq, pkt))
            self.cond.notify()

    def writer(self) -> None:
        while True:
            with self.cond:
                while not self.heap or self.heap[0][0] > time.monotonic():
                    self.cond.wait(None if not self.heap else max(0.0, self.heap[0][0] - time.monotonic()))
                _due, _s, pkt = heapq.heappop(self.heap)
            try:
                os.write(self.fd, pkt)
                self.counts["passed"] += 1
                self.counts["bytes"] += len(pkt)
            except OSError:
                pass

    def run(self) -> None:
        threading.Thread(target=self.writer, name="linkemu-writer", daemon=True).start()
        while True:
            self.on_packet(os.read(self.fd, 65536))


def main(argv: list[str]) -> int:
    if len(argv) != 6:
        sys.stderr.write(__doc__.splitlines()[2].strip() + "\n")
        return 2
    tun, subnet, *nums = argv
    emu = Emulator(open_tun(tun), subnet, *(float(v) for v in nums))

    def set_outage(on: bool) -> None:
        emu.outage = on

    def end(*_a) -> None:
        sys.stdout.write(json.dumps(emu.counts) + "\n")
        sys.stdout.flush()
        os._exit(0)

    signal.signal(signal.SIGUSR1, lambda *_: set_outage(True))
    signal.signal(signal.SIGUSR2, lambda *_: set_outage(False))
    signal.signal(signal.SIGTERM, end)
    print("ready", flush=True)
    emu.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
