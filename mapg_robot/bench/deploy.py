"""A split deployment over a router, hosts as network namespaces (`mapg bench deploy`, tests/test_deploy_netns.py).

    with Deployment(workdir, secure=True) as d:          # root only (bench/netns.py)
        d.command("go to the fridge")                     # operator console -> edge -> robot
        d.stop(); d.outage(2.0); d.summary()

Hosts on one bridged LAN (10.77.0.0/24), the robot's link shaped like Wi-Fi (bench/netns.WIFI; tc
netem, or where the kernel has none the robot on 10.77.1.1 behind the userspace emulator bench/linkemu.py):
- robot 10.77.0.1: `mapg bus router` (the rmw_zenohd role), `mapg sim --live` (the base) and
  `mapg node control` (follower + collision monitor), clients of the local router; the `base` probe
  (bench/deploy_probe.py) records what reaches the base;
- edge 10.77.0.2: `mapg run --nodes grounding,planner --map GT --robot 10.77.0.1`, and the `localiser`
  probe: the simulator's true pose published again on the edge as mapping_node.pose_topic, the
  stand-in for the mapping node there (so the pose the robot follows crosses the link, as it will);
- operator 10.77.0.3: the `console` probe (the consoles' client).
`edge="live"` replaces the edge's GT map and localiser with configs/deploy/edge.yaml's recipe: `mapg node
compress` on the robot; on the edge its own router, `mapg node republish` and `mapg run --nodes
mapping,grounding,planner` (bench/deploy_edge.py).
`save_map=DIR` (live edge) runs the mapping node as `mapg node mapping --save DIR` beside `mapg run --nodes
grounding,planner`, so its map can be scored when it ends (bench/deploy_quality.py).
`secure=True` runs the site of `mapg bus gen-certs` (each process its role's certificate, tls/ only,
the router's role ACL). Every process is a real `python -m mapg_robot ...` in its namespace.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

from mapg_robot.bench.netns import WIFI, Lan, LinkShape, Shaping, netem_available, tun_available
from mapg_robot.errors import MapgError

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "configs" / "deploy"
PORT = 7447
START_TIMEOUT_S = 180.0
#: the edge host's nodes: `gt` grounding + planner on the simulator's GT map and the `localiser` probe;
#: `live` the recipe of configs/deploy/edge.yaml (compress on the robot; edge router, republish, mapping +
#: grounding + planner on the edge: bench/deploy_edge.py)
EDGES = ("gt", "live")


class Probe:
    """A deploy_probe process: its JSON events collected by a reader thread, commands on stdin."""

    def __init__(self, lan: Lan, host: str, role: str, config: Path, env: dict[str, str],
                 extra: list[str] | None = None):
        self.role = role
        self.proc = lan.spawn(host, [sys.executable, "-m", "mapg_robot.bench.deploy_probe", role, str(config),
                                     *(extra or [])], env, stdout=subprocess.PIPE, stdin=subprocess.PIPE)
        self.events: list[dict[str, Any]] = []
        self.lines: list[str] = []
        self._cond = threading.Condition()
        threading.Thread(target=self._read, name=f"probe-{role}", daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                ev = json.loads(line)
            except json.JSONDecodeError:
                self.lines.append(line.rstrip())
                continue
            with self._cond:
                self.events.append(ev)
                self._cond.notify_all()

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def wait_for(self, pred: Callable[[dict], bool], timeout_s: float) -> dict | None:
        end = time.monotonic() + timeout_s
        with self._cond:
            seen = 0
            while True:
                for ev in self.events[seen:]:
                    if ev["ev"] == "error":
                        raise MapgError(f"the {self.role} probe failed: {ev['error']}")
                    if pred(ev):
                        return ev
                seen = len(self.events)
                left = end - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    return None
                self._cond.wait(min(left, 0.2))

    def end(self, timeout_s: float = 15.0) -> None:
        """End the probe (EOF on its stdin) and wait for it: its subscriptions are gone when this returns."""
        self.proc.stdin.close()
        self.proc.wait(timeout_s)

    def after(self, t: float, ev: str) -> list[dict]:
        with self._cond:
            return [e for e in self.events if e["ev"] == ev and e["t"] > t]


def secure_env(site: Any, role: str) -> dict[str, str]:
    """The environment that gives a process `role`'s certificate of `site` (bus/certs.py generate_site) under
    the secure profile."""
    cert, key = site.certificates[role]
    return {"MAPG_BUS__SECURITY__PROFILE": "secure", "MAPG_BUS__SECURITY__TLS__ROOT_CA_CERTIFICATE":
            str(site.ca_certificate), "MAPG_BUS__SECURITY__TLS__CERTIFICATE": str(cert),
            "MAPG_BUS__SECURITY__TLS__PRIVATE_KEY": str(key)}


def moving(ev: dict) -> bool:
    return ev["ev"] == "twist" and sum(abs(v) for v in ev["v"]) > 1e-3


def zero(ev: dict) -> bool:
    return ev["ev"] == "twist" and sum(abs(v) for v in ev["v"]) <= 1e-3


class Deployment:
    """The three hosts and their processes (see the module docstring); `close()` ends and removes all."""

    def __init__(self, workdir: str | Path, secure: bool = False, shape: LinkShape = WIFI, domain_id: int = 30,
                 seed: int = 7, rgbd: bool = True, edge: str = "gt",
                 start_pose: tuple[float, float, float] | None = None, save_map: str | Path | None = None,
                 tcp_retries2: int | None = None):
        if edge not in EDGES:
            raise MapgError(f"edge must be one of {', '.join(EDGES)} (got '{edge}')")
        self.workdir = Path(workdir)
        self.secure = secure
        self.edge_mode = edge
        # live edge: the mapping node in its own process, writing its map folder here when it ends (scoring)
        self.save_map = None if save_map is None else Path(save_map).resolve()
        # without the kernel's netem the robot's link is routed through the userspace emulator (bench/linkemu.py)
        # (neither: the rate alone with tbf, and Shaping.note says what was not applied)
        emulate = None if netem_available() or not tun_available() else "robot"
        # tcp_retries2: the hosts' kernels give up a TCP connection after that many retransmissions (None: 15)
        sysctls = {} if tcp_retries2 is None else {"net.ipv4.tcp_retries2": str(tcp_retries2)}
        self.lan = Lan(["robot", "edge", "operator"], emulate=emulate, sysctls=sysctls)
        self.robot_ip = self.lan.ip["robot"]
        self._logs: dict[str, Any] = {}
        try:
            self.shaping: Shaping = self.lan.shape("robot", shape)
            self._start(domain_id, seed, rgbd, start_pose)
        except BaseException:
            self.close()
            raise

    # -- set-up ----------------------------------------------------------------------------------
    def env(self, role: str, connect: str | None) -> dict[str, str]:
        """The environment of a process of `role` (robot, control, node, console) connecting to `connect`."""
        env = dict(os.environ, MAPG_BUS__DOMAIN_ID=str(self.domain_id), PYTHONUNBUFFERED="1")
        env.pop("MAPG_ROBOT", None)
        if connect is not None:
            env["MAPG_BUS__CONNECT"] = json.dumps([connect])
        if self.secure:
            env.update(secure_env(self.site, role))
        return env

    def mapg(self, name: str, host: str, args: list[str], env: dict[str, str]) -> subprocess.Popen:
        log = open(self.workdir / f"{name}.log", "w")
        self._logs[name] = log
        return self.lan.spawn(host, [sys.executable, "-m", "mapg_robot", *args], env, stdout=log)

    def log(self, name: str) -> str:
        p = self.workdir / f"{name}.log"
        return p.read_text(errors="replace") if p.exists() else ""

    def _alive(self, name: str, proc: subprocess.Popen) -> None:
        if proc.poll() is not None:
            raise MapgError(f"{name} exited with code {proc.returncode}: {self.log(name)[-600:]}")

    def _start(self, domain_id: int, seed: int, rgbd: bool, start_pose: tuple[float, float, float] | None) -> None:
        from mapg_robot.bus.certs import generate_site
        from mapg_robot.sim.gt import gt_paths

        self.domain_id = domain_id
        proto = "tls" if self.secure else "tcp"
        if self.secure:
            self.site = generate_site(self.workdir / "site", hosts=[self.robot_ip])
        local, remote = f"{proto}/127.0.0.1:{PORT}", f"{proto}/{self.robot_ip}:{PORT}"
        robot_cfg, edge_cfg, op_cfg = DEPLOY / "robot.yaml", DEPLOY / "edge.yaml", DEPLOY / "operator.yaml"
        self.router = self.mapg("router", "robot", ["bus", "router", "-c", str(robot_cfg), "--listen",
                                                    f"{proto}/0.0.0.0:{PORT}"],
                                dict(self.env("robot", None), MAPG_BUS__CONNECT="[]"))
        self._wait(lambda: "listening on" in self.log("router"), "the router", [("router", self.router)])
        gt_dir = self.workdir / "gt"
        sim_env = dict(self.env("robot", local), MAPG_SIM__LIVE__GT_DIR=str(gt_dir),
                       MAPG_SIM__LIVE__RGBD=json.dumps(rgbd))
        start = [] if start_pose is None else ["--start-pose", ",".join(f"{v:g}" for v in start_pose)]
        self.sim = self.mapg("sim", "robot", ["sim", "--live", "--seed", str(seed), "-c", str(robot_cfg), *start],
                             sim_env)
        self.base = Probe(self.lan, "robot", "base", robot_cfg, self.env("robot", local))
        self.gt_json = gt_paths(gt_dir.resolve() / f"apartment_s{seed}_live.mcap")[0]
        self._wait(lambda: self.gt_json.exists() and self._sim_answers(), "the simulator", [("sim", self.sim)])
        self.control = self.mapg("control", "robot", ["node", "control", "-c", str(robot_cfg)],
                                 self.env("control", local))
        procs = [("control", self.control), ("sim", self.sim)]
        if self.edge_mode == "live":
            from mapg_robot.bench.deploy_edge import live_procs, start_live

            start_live(self, proto, local, remote)
            procs += live_procs(self)
        else:
            edge_env = self.env("node", None)
            edge_env.pop("MAPG_BUS__CONNECT", None)
            self.edge = self.mapg("edge", "edge", ["run", "-c", str(edge_cfg), "--robot", self.robot_ip, "--nodes",
                                                  "grounding,planner", "--map", str(self.gt_json)], edge_env)
            self.localiser = Probe(self.lan, "edge", "localiser", edge_cfg, self.env("node", remote))
        procs.append(("edge", self.edge))
        self.console = Probe(self.lan, "operator", "console", op_cfg, self.env("console", remote))
        self._wait(lambda: self.console.wait_for(lambda e: e["ev"] == "ready", 0.1) is not None, "the console", procs)
        self._wait(self._nodes_up, "the grounding, planner and control nodes", procs)
        if self.edge_mode == "live":  # the mapping node's pose on the robot (what its control node follows)
            from mapg_robot.bench.deploy_edge import view

            self._wait(lambda: self.base.wait_for(lambda e: e["ev"] == "pose", 0.1) is not None,
                       "the edge mapping node's pose on the robot", procs)
            self._wait(lambda: (view(self) or {}).get("map") is not None, "the edge's first map on the console",
                       procs)

    def _sim_answers(self) -> bool:
        t = time.monotonic()
        self.base.send("speed")
        ev = self.base.wait_for(lambda e: e["ev"] == "speed" and e["t"] > t, 3.0)
        return ev is not None and "speed" in ev

    def _nodes_up(self) -> bool:
        t = time.monotonic()
        self.console.send("nodes")
        ev = self.console.wait_for(lambda e: e["ev"] == "nodes" and e["t"] > t, 5.0)
        want = {"grounding", "planner", "control"} | ({"mapping"} if self.edge_mode == "live" else set())
        return ev is not None and want <= set(ev["alive"])

    def _wait(self, pred: Callable[[], bool], what: str, procs: list[tuple[str, subprocess.Popen]],
              timeout_s: float = START_TIMEOUT_S) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for name, proc in procs:
                self._alive(name, proc)
            if pred():
                return
            time.sleep(0.1)
        raise MapgError(f"{what} did not come up within {timeout_s:g} s")

    # -- actions ---------------------------------------------------------------------------------
    def speed(self, timeout_s: float = 3.0) -> float | None:
        """The simulated base's true speed now (m/s), asked on the robot."""
        t = time.monotonic()
        self.base.send("speed")
        ev = self.base.wait_for(lambda e: e["ev"] == "speed" and e["t"] > t, timeout_s)
        return None if ev is None or "speed" not in ev else ev["speed"]

    def command(self, text: str, timeout_s: float = 40.0) -> dict[str, Any]:
        """Send `text` from the operator's console; {sent, reply, traj (robot receipt), moving} times (monotonic s)."""
        t0 = time.monotonic()
        self.console.send(f"cmd {text}")
        sent = self.console.wait_for(lambda e: e["ev"] == "sent" and e["t"] >= t0, 10.0)
        if sent is None:
            raise MapgError("the console probe did not send the command")
        reply = self.console.wait_for(lambda e: e["ev"] == "reply" and e["t"] > sent["t"], timeout_s)
        out: dict[str, Any] = {"text": text, "sent": sent["t"], "sent_wall_ns": sent.get("wall_ns"), "reply": reply}
        if reply is None or not reply.get("will_move"):
            return out
        end, traj, plan = time.monotonic() + timeout_s, None, None
        while traj is None and time.monotonic() < end:  # the trajectory on the robot, or a plan that failed
            traj = self.base.wait_for(lambda e: e["ev"] == "traj" and e["t"] > sent["t"], 0.1)
            plan = self.console.wait_for(lambda e: e["ev"] == "plan" and e["t"] > sent["t"]
                                         and e.get("goal_stamp_ns") == reply.get("stamp_ns"), 0.0)
            if traj is None and plan is not None and plan.get("status") not in ("planned", "fallback"):
                break
        if plan is None:  # this command's plan result (its goal carries the command's receipt stamp)
            plan = self.console.wait_for(lambda e: e["ev"] == "plan" and e["t"] > sent["t"]
                                         and e.get("goal_stamp_ns") == reply.get("stamp_ns"), 5.0)
        out.update(traj=None if traj is None else traj["t"], plan=plan)
        if traj is not None:
            mv = self.base.wait_for(lambda e: moving(e) and e["t"] > traj["t"], 10.0)
            out["moving"] = None if mv is None else mv["t"]
        return out

    def stop(self, timeout_s: float = 5.0) -> tuple[float, float | None]:
        """STOP from the console; (its publish time, the first zero Twist the robot got after it)."""
        t0 = time.monotonic()
        self.console.send("stop")
        ev = self.console.wait_for(lambda e: e["ev"] == "stop" and e["t"] >= t0, 5.0)
        if ev is None:
            raise MapgError("the console probe did not send the stop")
        z = self.base.wait_for(lambda e: zero(e) and e["t"] > ev["t"], timeout_s)
        return ev["t"], None if z is None else z["t"]

    def retransmits(self, host: str) -> int:
        """TCP segments `host`'s connections have retransmitted so far (ss -ti: the totals of `retrans:a/b`):
        a STOP slower than the link's delay that comes with one waited for TCP to resend a lost segment."""
        p = self.lan.run(host, ["ss", "-tiH", "state", "established"])
        return sum(int(m) for m in re.findall(r"retrans:\d+/(\d+)", p.stdout)) if p.returncode == 0 else 0

    def link_fresh(self, timeout_s: float = 5.0) -> bool | None:
        """Whether the operator's console has had a recent answer to its link pings (console/link.py)."""
        t = time.monotonic()
        self.console.send("link")
        ev = self.console.wait_for(lambda e: e["ev"] == "link" and e["t"] > t, timeout_s)
        return None if ev is None else bool(ev["fresh"])

    def outage(self, hold_s: float, watch_s: float = 3.0, during: str | None = None,
               force: bool = False) -> dict[str, Any]:
        """Cut the robot's link for `hold_s` (the base driving), then watch `watch_s` more. Returns the zero
        Twist and the true stop (< 5 cm/s) after the cut, and every moving Twist after that zero (motion
        replayed from the outage: there should be none). `during`: a console command typed meanwhile, once
        the console has seen the link down (its pings unanswered); `force`: typed at once and sent whatever
        the console thinks of the link (`cmd!`: only the grounding node's age check stands in its way)."""
        t_cut = time.monotonic()
        self.lan.outage("robot", True)
        try:
            z = self.base.wait_for(lambda e: zero(e) and e["t"] > t_cut, max(hold_s, 2.0))
            t_slow = None
            while t_slow is None and time.monotonic() < t_cut + hold_s:
                s = self.speed(1.0)
                if s is not None and s < 0.05:
                    t_slow = time.monotonic()
            if during is not None:
                while not force and self.link_fresh() is not False and time.monotonic() < t_cut + hold_s - 0.2:
                    time.sleep(0.05)  # an event polled: the console noticing the outage
                self.console.send(f"cmd{'!' if force else ''} {during}")
            time.sleep(max(0.0, t_cut + hold_s - time.monotonic()))
        finally:
            self.lan.outage("robot", False)
        t_back = time.monotonic()
        time.sleep(watch_s)
        t_zero = None if z is None else z["t"]
        replayed = [e for e in self.base.after(t_zero if t_zero is not None else t_cut, "twist") if moving(e)]
        return {"hold_s": hold_s, "cut": t_cut, "back": t_back, "zero_s": None if z is None else t_zero - t_cut,
                "slow_s": None if t_slow is None else t_slow - t_cut, "replayed": len(replayed),
                "speed_after": self.speed()}

    def intrude(self, duration_s: float = 4.0) -> dict[str, Any]:
        """A peer on the operator's network without credentials (tcp/ and tls/ to the router's port) for
        `duration_s`: what it received and how many replies it got, whether its 9.99 m/s reached the base (as
        cmd_vel, or as a teleop intent on the robot), and the trajectories the robot got meanwhile (its command)."""
        t0 = time.monotonic()
        eps = f"tcp/{self.robot_ip}:{PORT},tls/{self.robot_ip}:{PORT}"
        ca = str(self.site.ca_certificate) if self.secure else "-"
        argv = [sys.executable, "-m", "mapg_robot.bench.deploy_probe", "intruder", eps, ca, str(duration_s)]
        p = subprocess.run(self.lan.argv("operator", argv), capture_output=True, text=True, timeout=duration_s + 120,
                           env=dict(os.environ, MAPG_BUS__DOMAIN_ID=str(self.domain_id)))
        out = [json.loads(line) for line in p.stdout.splitlines() if line.startswith("{")]
        res = next((e for e in out if e["ev"] == "intruder"), None)
        if res is None:
            raise MapgError(f"the intruder probe failed: {(p.stderr or p.stdout)[-400:]}")
        fast = [e for e in self.base.after(t0, "twist") if abs(e["v"][0]) > 5.0]
        teleop = [e for e in self.base.after(t0, "teleop") if abs(e["v"][0]) > 5.0]
        return {"received": res["received"], "replies": res["replies"], "reached_base": len(fast),
                "teleop_reached": len(teleop), "planned": len(self.base.after(t0, "traj"))}

    def meter(self, seconds: float = 10.0) -> dict[str, list[float]]:
        """{topic: [msgs/s, bytes/s]} of every ROS topic as an edge subscriber to all of them receives it."""
        if getattr(self, "_meter", None) is None:
            self._meter = Probe(self.lan, "edge", "meter", DEPLOY / "edge.yaml",
                                self.env("node", f"{'tls' if self.secure else 'tcp'}/{self.robot_ip}:{PORT}"))
            if self._meter.wait_for(lambda e: e["ev"] == "ready", 60.0) is None:
                raise MapgError("the meter probe did not start")
        t = time.monotonic()
        self._meter.send(f"count {seconds}")
        ev = self._meter.wait_for(lambda e: e["ev"] == "meter" and e["t"] > t, seconds + 30)
        if ev is None:
            raise MapgError("the meter probe did not report")
        return ev["topics"]

    def settle(self, timeout_s: float = 15.0) -> bool:
        """Wait until the base stands still (true speed < 1 cm/s)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            s = self.speed()
            if s is not None and s < 0.01:
                return True
            time.sleep(0.1)
        return False

    def close(self) -> None:
        self.lan.close()  # SIGTERM to each process group (the control node sends its zero), then the namespaces
        for f in self._logs.values():
            f.close()

    def __enter__(self) -> Deployment:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
