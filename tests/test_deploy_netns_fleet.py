"""Issue 17 item 4 across hosts: three robots, each on its own host behind the shaped link, one edge (root only).

The fast test checks the hosts' wiring (bench/netns.py `emulate=[...]`): each robot host reaches the edge through
the link emulator (its round trip is the emulated Wi-Fi's, not a bridge's), and an outage cuts them all (one
access point). The slow one runs bench/deploy_fleet.py: three robots (router, simulator, control node each, in
/robot1../robot3), the edge serving all three, one console per robot on the operator's host: a command typed on
each robot's console plans and drives that robot only, and its STOP gives that robot a zero Twist.
`mapg bench deploy --robots 3` measures it (README).
"""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from mapg_robot.bench.netns import netns_unavailable, netem_available, tun_available
from tests.conftest import REPO

REASON = netns_unavailable()
needs_netns = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")

ECHO = ("import socket\ns = socket.socket()\ns.bind(('0.0.0.0', 9009))\ns.listen(8)\nprint('ready', flush=True)\n"
        "while True:\n    c, _ = s.accept()\n    while (d := c.recv(64)):\n        c.sendall(d)\n    c.close()\n")
RTT = ("import socket, sys, time\nc = socket.create_connection((sys.argv[1], 9009), timeout=3)\n"
       "c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)\nts = []\nfor _ in range(7):\n"
       "    t = time.monotonic(); c.sendall(b'x'); c.recv(8); ts.append(time.monotonic() - t)\n"
       "print(sorted(ts)[3])\n")


@needs_netns
@pytest.mark.skipif(netem_available() or not tun_available(), reason="the hosts share the userspace emulator only "
                    "where the kernel has no netem (with netem each has its own shaped link)")
def test_several_robot_hosts_behind_the_emulated_link():
    from mapg_robot.bench.netns import WIFI, Lan

    hosts = ["robot1", "robot2", "robot3"]
    with Lan([*hosts, "edge"], emulate=hosts) as lan:
        assert [lan.ip[h] for h in hosts] == ["10.77.1.1", "10.77.1.2", "10.77.1.3"]
        lan.shape("robot1", WIFI)
        srv = lan.spawn("edge", [sys.executable, "-c", ECHO], stdout=subprocess.PIPE)
        assert srv.stdout.readline().strip() == "ready"
        for h in hosts:
            p = lan.run(h, [sys.executable, "-c", RTT, lan.ip["edge"]])
            assert p.returncode == 0, p.stderr
            assert float(p.stdout) >= 0.010, (h, p.stdout)  # 15 +- 5 ms each way; across the bridge alone < 1 ms
        lan.outage("robot1", True)
        cut = lan.run("robot3", [sys.executable, "-c", RTT, lan.ip["edge"]])
        assert cut.returncode != 0 and "timed out" in cut.stderr, cut  # every robot host is cut
        lan.outage("robot1", False)
        assert lan.run("robot3", [sys.executable, "-c", RTT, lan.ip["edge"]]).returncode == 0


@pytest.mark.parametrize("extra", [["--secure"], ["--tcp-retries2", "3"]])
def test_robots_takes_the_open_gt_fleet_only(extra):
    p = subprocess.run([sys.executable, "-m", "mapg_robot", "bench", "deploy", "--robots", "2", *extra],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 1 and "--robots measures the open profile" in p.stderr, p
    assert p.stderr.strip().count("\n") == 0 and "Traceback" not in p.stderr


@pytest.mark.slow  # 3 robots' processes and the edge's for each: 2-4 minutes on the shared 2 cores
@needs_netns
def test_three_robots_each_commanded_and_stopped_through_its_own_namespace(tmp_path):
    from mapg_robot.bench.deploy_fleet import FleetDeployment

    with FleetDeployment(tmp_path, robots=3) as f:
        print(f.shaping.note)
        f.serve(3)
        for r in f.robots:
            t0 = time.monotonic()
            res = r.command("go to the fridge")
            assert res["reply"] and res["reply"].get("will_move"), res
            assert res.get("traj") is not None and res.get("moving") is not None, res
            t_stop, t_zero = r.stop()
            assert t_zero is not None and t_zero - t_stop < 1.0, (r.ns, t_stop, t_zero)
            r.settle()
            assert f.crossed(r, t0) == 0, r.ns  # nothing of it reached the other two robots
            print(r.ns, f"trajectory {1e3 * (res['traj'] - res['sent']):.0f} ms, STOP {1e3 * (t_zero - t_stop):.0f} ms")
