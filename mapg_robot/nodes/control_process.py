"""The control node in its own child process, supervised by `mapg run` (`control_node.placement: process`).

Why: Python's GIL. Mapping, grounding and planning in the same process hold it for tens to
hundreds of milliseconds, so a control thread beside them misses its 20 ms period ("the control
loop missed its deadline: 402 ms" on a loaded machine). In its own process the loop has its own
interpreter, its own deadline and, when the system permits, a real-time priority.

    cp = ControlProcess(cfg, bus)   # bus: the runtime's (the child's status and state are read on it)
    cp.start(); cp.status(); cp.failure; cp.stop(); cp.close()   # as a Node, so Runtime supervises it

The child is `python -m mapg_robot.nodes.control_process RESOLVED.yaml`: the parent's resolved
config (`dump_config`, no MAPG_* environment applied again) with a bus of its own on the same
Zenoh network (`child_bus_config`: the runtime's connect endpoints plus the runtime's listen
endpoints, listening itself on a free port of the same interfaces). It raises its priority
(`raise_priority`: SCHED_FIFO `control_node.realtime_priority`, else nice `control_node.nice`,
else none; what it got is logged and in the status), prints `ready <priority>` and serves until
SIGTERM or until its stdin (a pipe from the parent) closes: the parent dying in any way,
SIGKILL too, ends the child, so no orphan keeps driving. Its start-up heap is frozen out of the
garbage collector (`freeze_heap`: a full collection paused the loop by 130 ms). It ignores SIGINT: Ctrl-C reaches the
whole process group, and the parent stops it first. Closing sends the base its zero Twist.
`close()` stops the child first (SIGTERM, waits, SIGKILL as a last resort); a child that exits on
its own is a failure like a dead node's (`failure`, status ERROR, the runtime's exit code).
"""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from mapg_robot.nodes.base import ERROR, STALE, NodeStatus

log = logging.getLogger(__name__)
STRING, DIAGNOSTIC_ARRAY = "std_msgs/msg/String", "diagnostic_msgs/msg/DiagnosticArray"
_TCP = re.compile(r"^(tcp|udp)/(\[[0-9a-fA-F:.]+\]|[A-Za-z0-9_.\-]+):(\d+)$")
_ANY = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}


def raise_priority(realtime_priority: int, nice: int) -> str:
    """Best effort, for this thread and the threads it starts later: SCHED_FIFO, else a nice value (for every
    thread of the process: Linux keeps one per thread).
    Returns what was obtained (one phrase); never raises for lack of permission."""
    tried = []
    if realtime_priority > 0 and hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(realtime_priority))
            return f"SCHED_FIFO {realtime_priority}"
        except OSError as exc:
            tried.append(f"SCHED_FIFO {realtime_priority}: {exc.strerror or exc}")
    if nice != 0 and hasattr(os, "nice"):
        try:
            os.nice(nice - os.nice(0))
            _renice_threads(nice)
            return f"nice {os.nice(0)}"
        except OSError as exc:
            tried.append(f"nice {nice}: {exc.strerror or exc}")
    return "normal priority" + (f" ({'; '.join(tried)})" if tried else "")


def _renice_threads(nice: int) -> None:
    """Linux keeps a nice value per thread: give it to the threads started before (numpy's BLAS pool)."""
    for task in Path("/proc/self/task").glob("*"):
        try:
            os.setpriority(os.PRIO_PROCESS, int(task.name), nice)
        except (OSError, ValueError):  # a thread that has ended since
            pass


def freeze_heap() -> None:
    """Move every object alive now (the imported modules, the typestore, the node) out of the cyclic
    garbage collector's reach: a full collection of them took 135 ms on a loaded 2-core box, which
    came out as 120-130 ms gaps between control ticks; what the loop allocates stays collected."""
    import gc

    gc.collect()
    gc.freeze()


def _free_port(host: str) -> int:
    family = socket.AF_INET6 if host.startswith("[") else socket.AF_INET
    with socket.socket(family) as s:
        s.bind((host.strip("[]"), 0))
        return s.getsockname()[1]


def child_bus_config(bus_cfg: Any) -> Any:
    """The child's BusConfig: the parent's network, reachable from the parent and its peers."""
    if bus_cfg.mode == "client":  # a client only talks through its router: the same router
        return bus_cfg.model_copy(update={"node_name": f"{bus_cfg.node_name}_control"})
    connect, listen = list(bus_cfg.connect), []
    for ep in bus_cfg.listen:
        m = _TCP.match(ep)
        if m is None:
            continue
        proto, host, port = m.groups()
        connect.append(f"{proto}/{_ANY.get(host, host)}:{port}")
        listen.append(f"{proto}/{host}:{_free_port(_ANY.get(host, host))}")
    return bus_cfg.model_copy(update={"connect": connect, "listen": listen, "node_name": f"{bus_cfg.node_name}_control"})


def with_listen_endpoint(cfg: Any) -> Any:
    """`cfg` with a loopback listen endpoint on the runtime's bus when it has none (a peer the child
    can connect to; Zenoh peers that only connect to a third do not see each other)."""
    b = cfg.bus
    if b.mode == "client" or any(_TCP.match(ep) for ep in b.listen):
        return cfg
    bus = b.model_copy(update={"listen": [*b.listen, f"tcp/127.0.0.1:{_free_port('127.0.0.1')}"]})
    return cfg.model_copy(update={"bus": bus})


class ControlProcess:
    """The parent's handle of the control child process; see the module docstring."""

    name = "control"

    def __init__(self, cfg: Any, bus: Any, start_timeout_s: float = 60.0):
        from mapg_robot.config.app import dump_config

        self.cfg, self.bus, self.start_timeout_s = cfg, bus, start_timeout_s
        self.stop_event, self.ready = threading.Event(), threading.Event()
        self.failure: str | None = None
        self.priority = "not started"
        self.returncode: int | None = None
        self._proc: subprocess.Popen | None = None
        self._closing = False
        self._lock = threading.Lock()
        self._state: dict[str, Any] = {}
        self._diag: tuple[int, str] | None = None
        self._last_err = ""
        self._threads: list[threading.Thread] = []
        self._dir = tempfile.TemporaryDirectory(prefix="mapg-control-")
        self.config_path = Path(self._dir.name) / "control.resolved.yaml"
        child = cfg.model_copy(update={"bus": child_bus_config(cfg.bus)})
        self.config_path.write_text(dump_config(child), encoding="utf-8")
        cn = cfg.control_node
        self._subs = [bus.subscribe(cn.state_topic, STRING, self._on_state),
                      bus.subscribe(cn.status_topic, DIAGNOSTIC_ARRAY, self._on_diag)]

    # ---------------------------------------------------------------- what the child says
    def _on_state(self, msg: Any, _info: Any) -> None:
        try:
            doc = json.loads(msg.data)
        except ValueError:
            return
        with self._lock:
            self._state = doc

    def _on_diag(self, msg: Any, _info: Any) -> None:
        for st in msg.status:
            if st.name == "mapg/control":
                with self._lock:
                    self._diag = (int(st.level), str(st.message))

    # ---------------------------------------------------------------- life cycle
    def start(self) -> None:
        if self._proc is not None:
            return
        self._proc = subprocess.Popen([sys.executable, "-m", "mapg_robot.nodes.control_process", str(self.config_path)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for fn, name in ((self._read_stdout, "stdout"), (self._read_stderr, "stderr")):
            t = threading.Thread(target=fn, name=f"control-process-{name}", daemon=True)
            t.start()
            self._threads.append(t)

    def _read_stdout(self) -> None:
        assert self._proc is not None and self._proc.stdout is not None
        for line in self._proc.stdout:
            if line.startswith("ready"):
                self.priority = line[len("ready"):].strip() or "normal priority"
                log.info("control process %d is running (%s)", self._proc.pid, self.priority)
                self.ready.set()
        rc = self._proc.wait()
        self.returncode = rc
        if not self._closing:
            what = f"the control process exited with code {rc}" if rc >= 0 else \
                f"the control process was killed by signal {-rc}"
            self.failure = f"{what}{': ' + self._last_err if self._last_err else ''}; the base's own command timeout stops it"
            log.error("%s", self.failure)
        self.stop_event.set()

    def _read_stderr(self) -> None:
        assert self._proc is not None and self._proc.stderr is not None
        for line in self._proc.stderr:
            line = line.rstrip()
            if line:
                self._last_err = line
                log.warning("%s", line)

    def wait_ready(self, timeout_s: float | None = None) -> bool:
        """True once the child is serving (False when it died first; on timeout also a failure)."""
        limit = self.start_timeout_s if timeout_s is None else timeout_s
        end = time.monotonic() + limit
        while not self.ready.wait(0.05):
            if self.stop_event.is_set():
                return False
            if time.monotonic() > end:
                self.failure = self.failure or f"the control process {self.pid} did not start within {limit:.0f} s"
                return False
        return True

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    def wait(self, timeout_s: float | None = None) -> bool:
        return self.stop_event.wait(timeout_s)

    def stop(self) -> None:
        """Ask the child to stop (signal-handler safe: a flag and one kill(2))."""
        self._closing = True  # its exit is no failure now
        proc = self._proc
        if proc is not None and proc.poll() is None:
            try:
                os.kill(proc.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop the child (it sends zero velocity as it closes), wait for it, then unsubscribe."""
        self._closing = True
        proc = self._proc
        if proc is not None:
            self.stop()
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                log.error("the control process %d did not stop in %.0f s: killed", proc.pid, timeout_s)
                proc.kill()
                proc.wait(5.0)
            if proc.stdin is not None:
                try:
                    proc.stdin.close()
                except OSError:
                    pass
            for t in self._threads:
                t.join(2.0)
            self.returncode = proc.returncode
        self.stop_event.set()
        for sub in self._subs:
            sub.close()
        self._subs = []
        self._dir.cleanup()

    def status(self) -> NodeStatus:
        with self._lock:
            st, diag = dict(self._state), self._diag
        values = {k: st.get(k) for k in ("status", "progress", "tracking_error_m", "pose_age_s", "pose_time",
                                         "missed_deadlines", "max_gap_ms", "pose_jumps", "replans", "trajectories")}
        values.update(command_sent=st.get("command_sent"), peers_lost=",".join(st.get("peers_lost") or []),
                      pid=self.pid, priority=self.priority)
        if self.failure:
            return NodeStatus(ERROR, self.failure, values)
        if diag is None:
            return NodeStatus(STALE, f"the control process {self.pid} is starting", values)
        return NodeStatus(diag[0], diag[1], values)


# -------------------------------------------------------------------- the child
def main(argv: list[str] | None = None) -> int:
    """The child: serve the control node of the resolved config at argv[0] (see the module docstring)."""
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import MapgError

    args = sys.argv[1:] if argv is None else argv
    # Ctrl-C reaches the whole process group: the parent stops this child first (SIGTERM), so the
    # exit is the parent's decision, and a child that ends on its own is a failure it reports
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="control process: %(message)s")
    try:
        cfg = load_config(args[0], environ={})
        cn = cfg.control_node
        priority = raise_priority(cn.realtime_priority, cn.nice)  # before any thread: they inherit it
        from mapg_robot.nodes.control_node import ControlNode

        node = ControlNode(cfg)
    except (MapgError, IndexError) as exc:
        print(f"control process: {exc}", file=sys.stderr, flush=True)
        return 2
    node.priority = priority
    freeze_heap()
    signal.signal(signal.SIGTERM, lambda *_: node.stop())

    def parent_watch() -> None:  # EOF: the parent is gone (or closed the pipe): stop
        try:
            while sys.stdin.read(4096):
                pass
        except (OSError, ValueError):
            pass
        node.stop()

    threading.Thread(target=parent_watch, name="control-parent-watch", daemon=True).start()
    try:
        node.start()
        if priority.startswith("normal"):
            log.warning("running at %s", priority)
        print(f"ready {priority}", flush=True)
        while not node.wait(0.5):
            pass
    finally:
        node.close()
    return 1 if node.failure else 0


if __name__ == "__main__":
    sys.exit(main())
