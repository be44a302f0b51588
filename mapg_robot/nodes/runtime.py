"""The live runtime: mapping, grounding, planner and control nodes in one process on one bus (`mapg run`).

    rt = Runtime(cfg)                 # builds the nodes (bad config / map / calibration: MapgError, nothing open)
    rt.start(); ...; rt.summary()     # one dict per node: level, message, key values
    rt.close()                        # control first (zero velocity), then the others, then the bus

A node whose worker dies stops alone: it withdraws its presence token and reports ERROR, the
control node (watching its peers) stops the base and refuses trajectories, and the other nodes
keep running (mapping keeps its map, grounding still answers) until a signal stops the runtime;
`failures` says what died.

`control_placement="process"` (what `mapg run` passes from `control_node.placement`) runs the
control node in its own child process (nodes/control_process.py: its own GIL, deadline and
priority) on the same bus, supervised like the others: its status is read from the bus, a dead
child is a failure, and it is closed first.

The runtime's heap is kept out of the garbage collector's full collections (nodes/heap.py): frozen
once the nodes have started, and again once every node that warms up on its first map (grounding,
planner: their `warm` event) has, so the imports and tables of the first command are frozen too;
`close` gives them back. A full collection of them paused every node of the process for 130-230 ms.

`nodes` picks a subset (one node per process is `mapg node <name>`); `map_path` gives the
grounding and planner nodes a fixed map (a map folder, or a simulator GT JSON with its YAML)
instead of the mapping node's graph and /map. The pose must then be in that map's frame: a
localiser (or the simulator's ground truth) publishes `mapping_node.pose_topic`, and the mapping
node, whose map frame is its own, is normally left out (`FIXED_MAP_NODES`).
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from mapg_robot.errors import MapgError

NODE_NAMES = ("mapping", "grounding", "planner", "control")
SHUTDOWN_ORDER = ("control", "nav2", "planner", "grounding", "mapping")  # the base gets its zero first
FIXED_MAP_NODES = ("grounding", "planner", "control")
#: `mapg run --nav2`: Nav2 plans and drives; our planner and follower stay off (never two stacks)
NAV2_NODES = ("mapping", "grounding", "nav2")
ALL_NODE_NAMES = ("mapping", "grounding", "planner", "control", "nav2")
DRIVING_NODES = ("planner", "control")


def nav2_nodes(nodes: tuple[str, ...]) -> tuple[str, ...]:
    """`nodes` for Nav2 mode: the planner and control nodes replaced by the Nav2 bridge."""
    out = [n for n in nodes if n not in DRIVING_NODES]
    if "nav2" not in out:
        out.append("nav2")
    return tuple(n for n in ALL_NODE_NAMES if n in out)


def parse_nodes(text: str | None) -> tuple[str, ...]:
    """Node names from 'mapping,grounding,...' (None / empty = all), in start order; MapgError otherwise."""
    if not text:
        return NODE_NAMES
    names = [n.strip() for n in text.split(",") if n.strip()]
    bad = [n for n in names if n not in ALL_NODE_NAMES]
    if bad or not names:
        what = ", ".join(bad) if bad else repr(text)
        raise MapgError(f"unknown node(s) {what}; choose from {', '.join(ALL_NODE_NAMES)}")
    if "nav2" in names and any(n in DRIVING_NODES for n in names):
        raise MapgError("the nav2 bridge and our planner / control nodes never run together: "
                        "two stacks would drive the base")
    return tuple(n for n in ALL_NODE_NAMES if n in names)


def build_node(name: str, cfg, bus=None, map_path: str | Path | None = None):
    """One node by name; `bus` shared (else the node opens its own from cfg.bus)."""
    if name == "mapping":
        from mapg_robot.nodes.mapping_node import MappingNode

        return MappingNode(cfg, bus=bus)
    if name == "grounding":
        from mapg_robot.nodes.grounding_node import GroundingNode

        return GroundingNode(cfg, bus=bus, map_path=map_path)
    if name == "planner":
        from mapg_robot.nodes.planner_node import PlannerNode

        return PlannerNode(cfg, bus=bus, map_path=map_path)
    if name == "control":
        from mapg_robot.nodes.control_node import ControlNode

        return ControlNode(cfg, bus=bus)
    if name == "nav2":
        from mapg_robot.nodes.nav2_bridge import Nav2Bridge

        return Nav2Bridge(cfg, bus=bus)
    raise MapgError(f"unknown node '{name}'; choose from {', '.join(ALL_NODE_NAMES)}")


class Runtime:
    """Several nodes sharing one Bus (see the module docstring)."""

    def __init__(self, cfg, nodes: tuple[str, ...] = NODE_NAMES, map_path: str | Path | None = None, bus=None,
                 control_placement: str = "thread"):
        from mapg_robot.bus.session import Bus

        child = control_placement == "process" and "control" in nodes
        if control_placement not in ("process", "thread"):
            raise MapgError(f"control placement must be 'process' or 'thread' (got '{control_placement}')")
        if child and bus is None:
            from mapg_robot.nodes.control_process import with_listen_endpoint

            cfg = with_listen_endpoint(cfg)  # the child connects to this process's session
        self.cfg = cfg
        self.stop_event = threading.Event()
        self._frozen, self._closed = 0, False  # heap.freeze calls to release on close (nodes/heap.py)
        self._heap_lock = threading.Lock()
        self._owns_bus = bus is None
        self.bus = bus if bus is not None else Bus(cfg.bus)
        self.nodes: dict[str, Any] = {}
        try:
            for name in nodes:
                if name == "control" and child:
                    from mapg_robot.nodes.control_process import ControlProcess

                    self.nodes[name] = ControlProcess(cfg, self.bus)
                else:
                    self.nodes[name] = build_node(name, cfg, self.bus, map_path)
        except BaseException:
            self.close()
            raise

    def start(self) -> None:
        """Start the nodes; a control child process first, serving before the others start (a trajectory
        planned while it still boots would be lost), up to its start timeout (then it is a failure)."""
        child = self.nodes.get("control")
        if child is not None and hasattr(child, "wait_ready"):
            child.start()
            if child.wait_ready() and "planner" in self.nodes:  # and its trajectory subscriber has reached us
                self.nodes["planner"].traj_pub.wait_for_subscribers(child.start_timeout_s)
        for node in self.nodes.values():
            node.start()
        self._freeze()
        warm = [n.warm for n in self.nodes.values() if isinstance(getattr(n, "warm", None), threading.Event)]
        if warm:
            threading.Thread(target=self._freeze_when_warm, args=(warm,), name="runtime-heap", daemon=True).start()

    def _freeze(self) -> None:
        from mapg_robot.nodes import heap

        with self._heap_lock:
            if not self._closed:
                heap.freeze()
                self._frozen += 1

    def _freeze_when_warm(self, events: list) -> None:
        """Freeze the heap again once every node's first-map warm-up is done (nodes/heap.py)."""
        for ev in events:
            while not ev.wait(0.1):
                if self.stop_event.is_set() or self._closed:
                    return
        if not self.stop_event.is_set():
            self._freeze()

    def stop(self) -> None:
        """Ask every node to stop (signal-handler safe: sets events only)."""
        self.stop_event.set()
        for node in self.nodes.values():
            node.stop()

    def wait(self, timeout_s: float | None = None) -> bool:
        """True once the runtime was asked to stop, or every node has stopped (a failed node alone does not
        stop the others: see the module docstring)."""
        import time

        end = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if self.stop_event.is_set() or all(n.stop_event.is_set() for n in self.nodes.values()):
                return True
            if end is not None and time.monotonic() >= end:
                return False
            time.sleep(0.05)

    @property
    def failures(self) -> list[str]:
        return [n.failure for n in self.nodes.values() if n.failure]

    def close(self) -> None:
        """Close the nodes, control first (it sends zero velocity), then the bus; the heap is given back
        even when a node's close raises (else the process's heap stayed frozen for good)."""
        try:
            for name in sorted(self.nodes, key=lambda n: SHUTDOWN_ORDER.index(n) if n in SHUTDOWN_ORDER else 99):
                self.nodes[name].close()
            if self._owns_bus and not self.bus.closed:
                self.bus.close()
        finally:
            from mapg_robot.nodes import heap

            with self._heap_lock:
                self._closed = True
                for _ in range(self._frozen):
                    heap.release()
                self._frozen = 0

    def __enter__(self) -> "Runtime":
        self.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

    def summary(self) -> dict[str, dict[str, Any]]:
        """name -> {level, message, values} of every node (their status() now)."""
        out = {}
        for name, node in self.nodes.items():
            st = node.status()
            out[name] = {"level": st.level, "message": st.message, "values": st.values}
        return out
