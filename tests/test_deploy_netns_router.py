"""Issue 17: `mapg bus router` (and a client) stopped while the link to the other host is gone (root only).

Two hosts as network namespaces (bench/netns.py): the robot's router, the edge's router connected to it and two
edge processes that are clients of the robot's router across the link (`mapg node republish`; `mapg run --nodes
grounding,planner --map GT --robot ROBOT`, the GT-edge recipe). The edge's port
is taken off the bridge (its packets vanish, as out of Wi-Fi range) and every process gets SIGTERM: each ends
with exit 0 and one line, no traceback. The routers say their goodbye could not be delivered (Zenoh's close
times out after 10 s: before, that error ended `mapg bus router` with exit 3, "internal error").
"""

from __future__ import annotations

import json
import os
import signal
import sys

import pytest

from mapg_robot.bench.netns import netns_unavailable
from tests.conftest import REPO, wait_for

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")


def _established(lan, host: str, peer: str) -> int:
    """TCP connections from `host` to `peer` in state ESTABLISHED (ss in the host's namespace)."""
    p = lan.run(host, ["ss", "-tnH", "state", "established", "dst", peer])
    return len(p.stdout.strip().splitlines()) if p.returncode == 0 else 0


def _handles_sigterm(pid: int) -> bool:
    """Whether process `pid` has installed its SIGTERM handler (SigCgt in /proc): it is up and will shut down
    by its own code, not by the signal's default action."""
    try:
        with open(f"/proc/{pid}/status") as f:
            caught = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(caught & (1 << (signal.SIGTERM - 1)))


def test_routers_and_a_client_exit_cleanly_when_their_link_is_gone_at_shutdown(tmp_path):
    from mapg_robot.bench.netns import Lan

    env = dict(os.environ, MAPG_BUS__DOMAIN_ID="33", MAPG_BUS__CONNECT="[]", PYTHONUNBUFFERED="1")
    env.pop("MAPG_DEBUG", None)
    mapg = [sys.executable, "-m", "mapg_robot"]
    with Lan(["robot", "edge"]) as lan:
        robot_ep = f"tcp/{lan.ip['robot']}:7447"
        logs = {n: open(tmp_path / f"{n}.log", "w") for n in ("robot_router", "edge_router", "client", "runtime")}
        procs = {
            "robot_router": lan.spawn("robot", [*mapg, "bus", "router", "--listen", "tcp/0.0.0.0:7447"], env,
                                      stdout=logs["robot_router"]),
            "edge_router": lan.spawn("edge", [*mapg, "bus", "router", "--listen", "tcp/127.0.0.1:7448",
                                              "--connect", robot_ep], env, stdout=logs["edge_router"]),
        }
        # `mapg run --robot` gives up at once on a router that is not there yet (one sentence): wait for it
        wait_for(lambda: "listening on" in (tmp_path / "robot_router.log").read_text(), 120.0, "the robot's router")
        procs |= {
            "client": lan.spawn("edge", [*mapg, "node", "republish", "-c", str(REPO / "configs/deploy/edge.yaml")],
                                dict(env, MAPG_BUS__CONNECT=json.dumps([robot_ep])), stdout=logs["client"]),
            "runtime": lan.spawn("edge", [*mapg, "run", "-c", str(REPO / "configs/deploy/edge.yaml"), "--robot",
                                          lan.ip["robot"], "--nodes", "grounding,planner", "--map",
                                          str(REPO / "logs/default.gt.json")],
                                 {k: v for k, v in env.items() if k != "MAPG_BUS__CONNECT"}, stdout=logs["runtime"]),
        }
        # the three edge processes connected to the robot's router (three TCP connections across the link)
        wait_for(lambda: _established(lan, "edge", lan.ip["robot"]) >= 3, 180.0, "the edge's three connections")
        for n, p in procs.items():
            assert p.poll() is None, (n, p.returncode, (tmp_path / f"{n}.log").read_text()[-600:])
            wait_for(lambda: _handles_sigterm(p.pid), 120.0, f"the {n}'s SIGTERM handler (serving)")
        lan.outage("edge", True)  # off the bridge: packets vanish, the interfaces stay up
        for p in procs.values():
            os.killpg(p.pid, signal.SIGTERM)
        codes = {n: p.wait(60.0) for n, p in procs.items()}  # Zenoh's close timeout is 10 s
        for f in logs.values():
            f.close()
    out = {n: (tmp_path / f"{n}.log").read_text() for n in procs}
    print({n: o.strip().splitlines()[-1:] for n, o in out.items()})
    assert codes == {"robot_router": 0, "edge_router": 0, "client": 0, "runtime": 0}, (codes, out)
    assert not any("Traceback" in o or "internal error" in o or "error:" in o for o in out.values()), out
    lasts = {n: out[n].strip().splitlines()[-1] for n in ("robot_router", "edge_router")}
    assert all(last.startswith("router stopped (") for last in lasts.values()), out
    # at least one goodbye met the dead link (a router whose session was already gone by its lease closes
    # cleanly: on a loaded box the edge router's did, once)
    assert any("goodbye could not reach" in last for last in lasts.values()), out
