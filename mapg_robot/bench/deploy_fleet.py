"""Several robots across the shaped link, one edge host serving them (`mapg bench deploy --robots N`; root).

    with FleetDeployment(workdir, robots=3) as f:       # hosts robot1..3, edge, operator (network namespaces)
        f.serve(2)                                      # the edge's nodes for /robot1 and /robot2
        f.robots[1].command("go to the fridge"); f.robots[1].stop()
        f.link_bytes("robot2"), f.edge_cpu_s()

Each robot is a host of its own on the Wi-Fi side of the link (bench/netns.py: behind one access point, so the
emulator's rate and its outages are theirs together; or each its own netem link where the kernel has it),
with what a robot runs (bench/deploy.py's GT recipe): its router (`mapg bus router`, the rmw_zenohd role),
`mapg sim --live` (seed 7's apartment, a start pose of bench/robots.HALL_POSES) and `mapg node control`, all in
its namespace (`MAPG_ROBOT__NAMESPACE=/robotI`: every topic and `mapg/**` key under it), and the `base` probe.
The edge host serves a robot with `mapg run --robot ROBOT_IP --nodes grounding,planner --map GT` and the
`localiser` probe (the simulator's true pose published again on the edge, so the pose the robot follows crosses
the link), in that robot's namespace, as a client of that robot's router; the operator host has one console
probe per robot. `serve(k)` starts the edge's nodes for the first k robots (the edge's CPU with 1, 2, 3).
Each robot is commanded through its own namespace: `FleetRobot.command` / `stop` are Deployment's, on that
robot's console and base probes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

from mapg_robot.bench.deploy import DEPLOY, PORT, START_TIMEOUT_S, Deployment, Probe
from mapg_robot.bench.netns import WIFI, Lan, LinkShape, netem_available, tun_available
from mapg_robot.errors import MapgError


class FleetRobot:
    """One robot of the fleet: its host, namespace, processes and probes. `command`, `stop`, `settle` and
    `speed` are Deployment's, through this robot's console (operator host) and base probe (its host)."""

    command = Deployment.command
    stop = Deployment.stop
    settle = Deployment.settle
    speed = Deployment.speed
    _sim_answers = Deployment._sim_answers

    def __init__(self, index: int, host: str, ip: str):
        self.index, self.host, self.ip = index, host, ip
        self.ns = f"/robot{index + 1}"
        self.procs: dict[str, subprocess.Popen] = {}
        self.base: Probe | None = None
        self.console: Probe | None = None
        self.localiser: Probe | None = None
        self.gt_json: Path | None = None

    def remote(self) -> str:
        return f"tcp/{self.ip}:{PORT}"


class FleetDeployment:
    """The robots' hosts, the edge and the operator (module docstring); `close()` ends and removes all."""

    def __init__(self, workdir: str | Path, robots: int = 3, shape: LinkShape = WIFI, domain_id: int = 30,
                 seed: int = 7):
        from mapg_robot.bench.robots import HALL_POSES

        if not 1 <= robots <= len(HALL_POSES):
            raise MapgError(f"a fleet of 1 to {len(HALL_POSES)} robots (got {robots})")
        self.workdir, self.domain_id, self.seed = Path(workdir), domain_id, seed
        hosts = [f"robot{i + 1}" for i in range(robots)]
        emulate = None if netem_available() or not tun_available() else hosts
        self.lan = Lan([*hosts, "edge", "operator"], emulate=emulate)
        self._logs: dict[str, Any] = {}
        self.robots = [FleetRobot(i, h, self.lan.ip[h]) for i, h in enumerate(hosts)]
        self.served = 0
        try:
            self.shaping = [self.lan.shape(h, shape) for h in (hosts[:1] if emulate else hosts)][0]
            for r in self.robots:
                self._start_robot(r, HALL_POSES[r.index])
        except BaseException:
            self.close()
            raise

    # -- processes -------------------------------------------------------------------------------
    def env(self, r: FleetRobot, connect: str | None) -> dict[str, str]:
        env = dict(os.environ, MAPG_BUS__DOMAIN_ID=str(self.domain_id), PYTHONUNBUFFERED="1",
                   MAPG_ROBOT__NAMESPACE=r.ns, MAPG_BUS__CONNECT=json.dumps([connect] if connect else []))
        env.pop("MAPG_ROBOT", None)
        return env

    def mapg(self, r: FleetRobot, name: str, host: str, args: list[str], env: dict[str, str]) -> None:
        log = open(self.workdir / f"{r.host}_{name}.log", "w")
        self._logs[f"{r.host}_{name}"] = log
        r.procs[name] = self.lan.spawn(host, [sys.executable, "-m", "mapg_robot", *args], env, stdout=log)

    def log(self, r: FleetRobot, name: str) -> str:
        p = self.workdir / f"{r.host}_{name}.log"
        return p.read_text(errors="replace") if p.exists() else ""

    def _wait(self, r: FleetRobot, pred: Callable[[], bool], what: str) -> None:
        end = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < end:
            for name, p in r.procs.items():
                if p.poll() is not None:
                    raise MapgError(f"{r.ns}'s {name} exited with code {p.returncode}: {self.log(r, name)[-600:]}")
            if pred():
                return
            time.sleep(0.1)
        raise MapgError(f"{r.ns}'s {what} did not come up within {START_TIMEOUT_S:g} s")

    def _start_robot(self, r: FleetRobot, pose: tuple[float, float, float]) -> None:
        """The robot's host: router, simulator, base probe, control node (module docstring)."""
        from mapg_robot.sim.gt import gt_paths

        local, robot_cfg = f"tcp/127.0.0.1:{PORT}", DEPLOY / "robot.yaml"
        self.mapg(r, "router", r.host, ["bus", "router", "-c", str(robot_cfg), "--listen", f"tcp/0.0.0.0:{PORT}"],
                  self.env(r, None))
        self._wait(r, lambda: "listening on" in self.log(r, "router"), "router")
        gt_dir = self.workdir / f"gt_{r.host}"
        self.mapg(r, "sim", r.host, ["sim", "--live", "--seed", str(self.seed), "-c", str(robot_cfg), "--start-pose",
                                     ",".join(f"{v:g}" for v in pose)],
                  dict(self.env(r, local), MAPG_SIM__LIVE__GT_DIR=str(gt_dir), MAPG_SIM__LIVE__RGBD="true"))  # the monitor needs its depth
        r.base = Probe(self.lan, r.host, "base", robot_cfg, self.env(r, local))
        r.gt_json = gt_paths(gt_dir.resolve() / f"apartment_s{self.seed}_live.mcap")[0]
        self._wait(r, lambda: r.gt_json.exists() and r._sim_answers(), "simulator")
        self.mapg(r, "control", r.host, ["node", "control", "-c", str(robot_cfg)], self.env(r, local))

    def serve(self, k: int) -> None:
        """Start the edge's nodes and the operator's console for robots up to the k-th; wait until each robot's
        console sees its grounding, planner and control nodes."""
        for r in self.robots[self.served:k]:
            edge_env = self.env(r, None)
            edge_env.pop("MAPG_BUS__CONNECT")
            self.mapg(r, "edge", "edge", ["run", "-c", str(DEPLOY / "edge.yaml"), "--robot", r.ip, "--nodes",
                                          "grounding,planner", "--map", str(r.gt_json)], edge_env)
            r.localiser = Probe(self.lan, "edge", "localiser", DEPLOY / "edge.yaml", self.env(r, r.remote()))
            r.console = Probe(self.lan, "operator", "console", DEPLOY / "operator.yaml", self.env(r, r.remote()))
        for r in self.robots[self.served:k]:
            self._wait(r, lambda: r.console.wait_for(lambda e: e["ev"] == "ready", 0.1) is not None, "console")
            self._wait(r, lambda: self._nodes_up(r), "grounding, planner and control nodes")
        self.served = max(self.served, k)

    @staticmethod
    def _nodes_up(r: FleetRobot) -> bool:
        t = time.monotonic()
        r.console.send("nodes")
        ev = r.console.wait_for(lambda e: e["ev"] == "nodes" and e["t"] > t, 5.0)
        return ev is not None and {"grounding", "planner", "control"} <= set(ev["alive"])

    # -- measurements ----------------------------------------------------------------------------
    def edge_pids(self) -> list[int]:
        """The edge host's processes: each served robot's `mapg run` and localiser probe."""
        return [p.pid for r in self.robots[:self.served] for p in (r.procs["edge"], r.localiser.proc)]

    def edge_cpu_s(self) -> float:
        """CPU seconds (user + system) the edge's processes have used so far (their threads included)."""
        from mapg_robot.bench.robots import proc_cpu_s

        return sum(proc_cpu_s(pid) for pid in self.edge_pids())

    def link_bytes(self, host: str) -> int:
        """Bytes `host`'s link has carried so far, both ways (its eth0's counters, everything across the link)."""
        p = self.lan.run(host, ["cat", "/proc/net/dev"])
        for line in p.stdout.splitlines():
            name, _, rest = line.partition(":")
            if name.strip() == "eth0":
                f = rest.split()
                return int(f[0]) + int(f[8])
        raise MapgError(f"{host} has no eth0 counters")

    def crossed(self, r: FleetRobot, t0: float) -> int:
        """Trajectories and moving Twists that robots other than `r` received since `t0` (a command for `r` that
        reached another robot; 0 when each is commanded through its own namespace only)."""
        from mapg_robot.bench.deploy import moving

        return sum(len(o.base.after(t0, "traj")) + sum(moving(e) for e in o.base.after(t0, "twist"))
                   for o in self.robots if o is not r)

    def close(self) -> None:
        self.lan.close()
        for f in self._logs.values():
            f.close()

    def __enter__(self) -> FleetDeployment:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
