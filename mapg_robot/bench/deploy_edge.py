"""The live edge of a split deployment (`Deployment(..., edge="live")`, bench/deploy.py): the recipe of
configs/deploy/edge.yaml's header, run for real in the namespaces.

- robot: also `mapg node compress -c configs/deploy/robot.yaml` (the camera -> image_transport's
  compressed topics, decimated), a client of the robot's router;
- edge: its own router (`mapg bus router -c configs/deploy/edge.yaml --listen tcp/127.0.0.1:7448 --connect
  tcp/ROBOT:7447`), and as its clients `mapg node republish` (compressed -> raw Images on /edge/<topic>) and
  `mapg run -c configs/deploy/edge.yaml --nodes mapping,grounding,planner`: the mapping node maps from the
  robot's scans, odometry and the republished camera, and its pose is what the robot's control node follows.
  With `secure=True` the edge's router and its clients hold node.pem (tls/ both ways; both routers enforce the
  role ACL, under which the console teleops, commands and stops: tests/test_secure_deploy_edge.py).

What crosses the link is measured at the edge host's interface (`link_rx_bytes`: the bytes its eth0 received,
every frame the robot and the operator sent it) and per topic by `topic_meter`: a probe on the edge, a
client of the edge's router, subscribed to exactly the topics the edge's nodes already subscribe to, so it
adds nothing to what the robot's router sends over (a router forwards one copy of a key per remote router).
"""

from __future__ import annotations

import json
import subprocess
import time
from typing import TYPE_CHECKING, Any

from mapg_robot.errors import MapgError

if TYPE_CHECKING:
    from mapg_robot.bench.deploy import Deployment

EDGE_PORT = 7448
EDGE_NODES = ("mapping", "grounding", "planner")


def crossing_topics(cfg) -> list[str]:
    """The robot's topics the edge's nodes read across the link: the mapping node's inputs with the camera
    replaced by what `mapg node compress` sends for it (mapping_topics.input_topics with edge.yaml)."""
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.nodes.compress_node import robot_streams
    from mapg_robot.nodes.mapping_topics import input_topics

    prefix = cfg.compress.edge_prefix.rstrip("/")
    local = {s.target for s in robot_streams(cfg)}
    inputs = [t for t in input_topics(cfg, Mapper(cfg)) if not t.startswith(prefix + "/")]
    return sorted(set(inputs) | local)


def start_live(d: Deployment, proto: str, local: str, remote: str) -> None:
    """Start the robot's compressor and the edge's router, republisher and mapping + grounding + planner
    (module docstring); wait for the edge router. `local` / `remote`: the robot router's endpoints on the
    robot and from the edge."""
    from mapg_robot.bench.deploy import DEPLOY

    robot_cfg, edge_cfg = str(DEPLOY / "robot.yaml"), str(DEPLOY / "edge.yaml")
    d.compress = d.mapg("compress", "robot", ["node", "compress", "-c", robot_cfg], d.env("robot", local))
    edge_ep = f"{proto}/127.0.0.1:{EDGE_PORT}"
    d.edge_router = d.mapg("edge_router", "edge", ["bus", "router", "-c", edge_cfg, "--listen", edge_ep, "--connect",
                                                   remote], dict(d.env("node", None), MAPG_BUS__CONNECT="[]"))
    d._wait(lambda: "listening on" in d.log("edge_router"), "the edge router", [("edge_router", d.edge_router)])
    d.edge_endpoint = edge_ep
    env = d.env("node", edge_ep)  # (`mapg` sets OMP_WAIT_POLICY=PASSIVE unless given: cli/main.py)
    d.republish = d.mapg("republish", "edge", ["node", "republish", "-c", edge_cfg], env)
    d.mapping = None
    if d.save_map is None:
        d.edge = d.mapg("edge", "edge", ["run", "-c", edge_cfg, "--nodes", ",".join(EDGE_NODES)], env)
        return
    # scored (bench/deploy_quality.py): the mapping node in a process of its own that writes its map folder when
    # it ends; grounding and planner read its graph and /map over the edge's router, as from one process
    d.mapping = d.mapg("mapping", "edge", ["node", "mapping", "-c", edge_cfg, "--save", str(d.save_map)], env)
    d.edge = d.mapg("edge", "edge", ["run", "-c", edge_cfg, "--nodes", ",".join(n for n in EDGE_NODES
                                                                                if n != "mapping")], env)


def view(d: Deployment, timeout_s: float = 5.0) -> dict[str, Any] | None:
    """What the operator's console shows now: {"map": {frame, shape, stamp_ns} | None, "pose": [x, y, yaw] | None}."""
    t = time.monotonic()
    d.console.send("view")
    return d.console.wait_for(lambda e: e["ev"] == "view" and e["t"] > t, timeout_s)


#: the warm-up drive from the operator's console (teleop fractions forward, seconds): the live map then covers
#: the metre ahead and behind the start that "go one meter forward / back" go to (bench/robots.WARMUP_DRIVE)
WARMUP_DRIVE = ((1.0, 3.0), (-1.0, 6.0), (1.0, 3.0))


def warm_up_drive(d: Deployment) -> None:
    """Teleop the base from the console along WARMUP_DRIVE (ahead, back, to the start), then wait until it stands."""
    from mapg_robot.bench.deploy import moving

    t0 = time.monotonic()
    for forward, seconds in WARMUP_DRIVE:
        t = time.monotonic()
        d.console.send(f"drive {forward} 0 0 {seconds}")
        if d.console.wait_for(lambda e: e["ev"] == "drove" and e["t"] > t, seconds + 30.0) is None:
            raise MapgError("the console probe did not finish its teleop drive")
        if d.base.wait_for(lambda e: moving(e) and e["t"] > t0, 0.0) is None:
            raise MapgError("the console's teleop did not move the base (under the secure profile: is "
                            "control_node.teleop_topic in bus.security.roles.teleop_topics?)")
    if not d.settle(30.0):
        raise MapgError("the base did not stand still after the warm-up drive")


#: how the control node ends a drive for good; `stale` ends it only when no replanned trajectory follows
ENDS = ("arrived", "stopped", "cancelled", "diverged")


def full_drive(d: Deployment, text: str, timeout_s: float = 60.0, replan_wait_s: float = 5.0) -> dict[str, Any]:
    """Send `text` from the console and follow the drive to its end: {"command": Deployment.command's dict,
    "end": the final status (None: none within timeout_s), "reason", "stale": the reasons of every stale stop
    on the way, "replans": trajectories after the first}. A stale stop after which no new trajectory reaches
    the robot within `replan_wait_s` ends the drive (`stale`: the operator would send the command again)."""
    r = d.command(text, timeout_s=timeout_s)
    out: dict[str, Any] = {"command": r, "end": None, "reason": None, "stale": [], "replans": 0}
    if r.get("traj") is None:
        return out
    t, end = r["traj"], time.monotonic() + timeout_s
    while time.monotonic() < end:
        ev = d.base.wait_for(lambda e: e["ev"] == "state" and e["t"] > t and e["status"] in (*ENDS, "stale"),
                             end - time.monotonic())
        if ev is None:
            break
        out.update(end=ev["status"], reason=ev["reason"])
        if ev["status"] != "stale":
            break
        out["stale"].append(ev["reason"])
        traj = d.base.wait_for(lambda e: e["ev"] == "traj" and e["t"] > ev["t"], replan_wait_s)
        if traj is None:
            break
        out["replans"] += 1
        t = traj["t"]
    return out


def edge_router_exit(d: Deployment) -> str | None:
    """After `d.close()`: None when the edge's router ended cleanly (exit 0, its goodbye sent), else why not."""
    code, tail = d.edge_router.returncode, "".join(d.log("edge_router").strip().splitlines()[-1:])
    clean = code == 0 and "router stopped" in tail and "goodbye could not reach" not in tail
    return None if clean else f"exit {code}: {tail}"


def live_procs(d: Deployment) -> list[tuple[str, subprocess.Popen]]:
    return [("compress", d.compress), ("edge_router", d.edge_router), ("republish", d.republish)] + (
        [("mapping", d.mapping)] if d.mapping is not None else [])


def link_rx_bytes(d: Deployment) -> int:
    """Bytes the edge host's interface has received (every frame from the robot and the operator)."""
    p = d.lan.run("edge", ["ip", "-j", "-s", "link", "show", "eth0"])
    if p.returncode != 0:
        raise MapgError(f"could not read the edge's interface counters: {p.stderr.strip()}")
    return int(json.loads(p.stdout)[0]["stats64"]["rx"]["bytes"])


def topic_meter(d: Deployment, topics: list[str], host: str = "edge"):
    """A meter probe counting only `topics`: on the edge a client of the edge's router, on the robot of the
    robot's (what the robot's processes publish there, before the link)."""
    from mapg_robot.bench.deploy import DEPLOY, PORT, Probe

    endpoint = d.edge_endpoint if host == "edge" else f"{'tls' if d.secure else 'tcp'}/127.0.0.1:{PORT}"
    p = Probe(d.lan, host, "meter", DEPLOY / f"{host}.yaml", d.env("node", endpoint), extra=[",".join(topics)])
    if p.wait_for(lambda e: e["ev"] == "ready", 60.0) is None:
        raise MapgError(f"the meter probe on the {host} did not start")
    return p


def count(probe, seconds: float, d: Deployment | None = None) -> dict[str, Any]:
    """{"topics": {topic: [msgs/s, bytes/s, None]}, "images": {topic: [w, h, encoding]}, "seconds"} over
    `seconds`, and with `d` the edge interface's received bytes/s over the same window ("link_bytes_s")."""
    t = time.monotonic()
    rx0 = link_rx_bytes(d) if d is not None else None
    probe.send(f"count {seconds}")
    ev = probe.wait_for(lambda e: e["ev"] == "meter" and e["t"] > t, seconds + 30)
    if ev is None:
        raise MapgError("the meter probe did not report")
    if d is not None:  # the counters bracket the probe's window (by an `ip` call at each end)
        ev["link_bytes_s"] = (link_rx_bytes(d) - rx0) / (time.monotonic() - t)
    return ev
