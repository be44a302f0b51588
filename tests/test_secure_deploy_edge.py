"""Issue 17, security across hosts: the live edge (bench/deploy_edge.py) under the secure profile.

The recipe of configs/deploy/edge.yaml in network namespaces, the robot's link shaped like Wi-Fi, and the
site of `mapg bus gen-certs`: every process holds its role's certificate, every link is tls/ (the edge's
router connects to the robot's with node.pem) and both routers enforce the role ACL. The operator's console
(console.pem, a client of the robot's router, the same ConsoleClient as on one machine) teleops the base,
commands it and stops it; a peer on the operator's network without credentials can neither publish (cmd_vel,
teleop, a command) nor subscribe or query. Waits poll events with deadlines.
"""

from __future__ import annotations

import math
import time

import pytest

from mapg_robot.bench.netns import netns_unavailable
from tests.test_deploy_netns_edge import START, _truth

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from mapg_robot.bench.deploy import Deployment

    from mapg_robot.bench.deploy_edge import edge_router_exit

    with Deployment(tmp_path_factory.mktemp("secure_edge"), secure=True, edge="live", start_pose=START) as d:
        print(f"\nrobot link: {d.shaping.note}")
        yield d
    assert edge_router_exit(d) is None, edge_router_exit(d)  # the link emulator ends last (bench/netns.py)


def test_the_authorised_console_teleops_the_base_through_the_router(site):
    """The console's teleop intent crosses to the robot's router under the role ACL and the control node drives
    the base with it: the true pose moves ahead, back, and to the start (bench/deploy_edge.WARMUP_DRIVE)."""
    from mapg_robot.bench.deploy import moving
    from mapg_robot.bench.deploy_edge import WARMUP_DRIVE

    start = _truth(site)
    for leg, (forward, seconds) in enumerate(WARMUP_DRIVE):
        t = time.monotonic()
        site.console.send(f"drive {forward} 0 0 {seconds}")
        assert site.console.wait_for(lambda e: e["ev"] == "drove" and e["t"] > t, seconds + 30.0) is not None
        if leg == 0:
            assert site.base.wait_for(lambda e: e["ev"] == "teleop" and e["t"] > t, 0.0) is not None
            assert site.base.wait_for(lambda e: moving(e) and e["t"] > t, 0.0) is not None, site.base.after(t, "state")
            assert site.settle(30.0)
            ahead = _truth(site)
            print(f"teleop {forward:g} x {seconds:g} s: true pose {start} -> {ahead}")
            assert math.dist(start[:2], ahead[:2]) > 0.3, (start, ahead)
    assert site.settle(30.0)


def test_the_authorised_console_commands_and_stops_the_base(site):
    """'go one meter forward' typed on the console is grounded and planned on the edge's live map and the base
    moves; STOP from the console reaches the base as a zero Twist."""
    r = site.command("go one meter forward", timeout_s=60.0)
    states = [(e["status"], e["reason"]) for e in site.base.after(r["sent"], "state")]
    assert r["reply"] is not None and r["reply"]["status"] == "grounded", (r, states)
    assert r.get("traj") is not None and r.get("moving") is not None, (r, states)
    print(f"command -> trajectory on the robot {r['traj'] - r['sent']:.3f} s, plan {r['plan']}")
    t_stop, t_zero = site.stop()
    assert t_zero is not None and t_zero - t_stop < 0.5, "STOP did not reach the base as a zero Twist"
    print(f"stop -> zero Twist on the robot {1e3 * (t_zero - t_stop):.1f} ms")
    assert site.settle(30.0)


def test_after_a_5_s_tls_outage_the_routers_reconnect_and_only_a_new_command_drives(site):
    """A 5 s outage of the robot's link under TLS while the base drives: the base gets its zero within the cmd
    timeout; the routers come back by themselves (the robot's closes the transport whose queue stayed blocked,
    the edge's connects again: each prints the link's changes) or keep their transport; the edge's fresh poses
    and the console's pings cross again; no trajectory or moving Twist reaches the base from the cut until a
    new command, which is planned from a fresh pose and drives."""
    from mapg_robot.bench.deploy_recovery import recovery

    from tests.test_deploy_netns_edge import _cfg

    timeout, limit = _cfg("robot").robot.base.cmd_timeout_s, _cfg("edge").planner_node.max_pose_age_s
    for _attempt in range(3):  # a stale-localisation stop before the cut (a loaded box): the operator repeats
        r = site.command("go one meter forward", timeout_s=60.0)
        if r.get("moving") is not None:
            break
        site.stop()
        site.settle(30.0)
    assert r.get("moving") is not None, r
    out = site.outage(5.0, watch_s=0.0)
    rec = recovery(site, out)
    print(f"outage 5 s: zero Twist {out['zero_s']} s after the cut; after the link came back: {rec}")
    assert out["zero_s"] is not None and out["zero_s"] <= timeout, out
    assert rec["routers"] in ("reconnected", "kept"), (rec, site.log("edge_router")[-800:], site.log("router")[-800:])
    assert rec["pose_s"] is not None and rec["console_s"] is not None, rec
    assert rec["replayed"] == 0 and rec["trajectories"] == 0, rec
    speed = site.speed()
    assert speed is not None and speed < 0.01, speed
    for attempt in range(3):
        again = site.command("go one meter back", timeout_s=60.0)
        if again.get("moving") is not None:
            break
        print(f"attempt {attempt + 1} after the outage: {again.get('reply')}, {again.get('plan')}")
        site.stop()
        site.settle(30.0)
    assert again.get("moving") is not None, again
    traj = site.base.after(again["sent"], "traj")[0]
    assert traj["age_s"] <= limit + (traj["t"] - again["sent"]), (traj, again)  # planned from a fresh pose
    site.stop()
    assert site.settle(30.0)


def test_a_peer_without_credentials_can_neither_publish_nor_subscribe(site):
    """tcp/ and tls/ (trusting the CA, no certificate) to the robot's router: its 9.99 m/s on /cmd_vel and as a
    teleop intent and its command reach nothing on the robot, and it receives and is answered nothing. The
    negative control (the same probe against an open router) is tests/test_deploy_netns.py's."""
    res = site.intrude(4.0)
    assert res == {"received": 0, "replies": 0, "reached_base": 0, "teleop_reached": 0, "planned": 0}, res
