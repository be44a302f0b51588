"""Two namespaced robots on one bus (bench/fleet.py): real loopback Zenoh through a router, two live
simulators, each robot's grounding, planner and control nodes on its GT map. A command to robot1 plans
and drives robot1 only; robot2's /cmd_vel stays silent; STOP to robot2 does not stop robot1."""

from __future__ import annotations

import math
import time

import pytest

from tests.conftest import wait_for


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    from mapg_robot.bench.fleet import Fleet
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    with Fleet(cfg, 2, localisation="gt", processes=False, gt_dir=tmp_path_factory.mktemp("gt"),
               domain_id=64) as f:
        f.wait_ready(120.0)
        yield f


def test_a_command_to_robot1_drives_robot1_only_and_stop_to_robot2_leaves_it_driving(fleet):
    r1, r2 = fleet.robots
    assert r1.bus.resolve("/cmd_vel") == "/robot1/cmd_vel" and r2.bus.resolve("/cmd_vel") == "/robot2/cmd_vel"
    p2_start = r2.sim.status()["pose"]
    cid, t0 = r1.send("go one meter forward")
    res = wait_for(lambda: r1.result(cid), 60.0, "robot1's grounding result")
    assert res["status"] == "grounded", res
    assert r2.result(cid) is None  # robot2's grounding node never saw it
    wait_for(lambda: r1.first_trajectory_after(t0), 60.0, "robot1's trajectory")
    wait_for(lambda: any(abs(tw[0]) > 0.02 for tw in r1.twists_after(t0)), 30.0, "robot1 driving")
    assert r2.first_trajectory_after(t0) is None and r2.twists_after(t0) == []  # robot2: nothing planned, silent
    # STOP to robot2 while robot1 drives: robot2's control node stops, robot1 keeps following
    wait_for(lambda: (r1.last_state() or {}).get("status") == "following", 30.0, "robot1 following")
    t_stop = time.monotonic()
    r2.stop()
    wait_for(lambda: any(s.get("status") == "stopped" for s in r2.states_after(t_stop)), 15.0, "robot2's stop")
    states = r1.states_after(t_stop)
    assert all(s.get("status") != "stopped" for s in states), states[-3:]
    wait_for(lambda: (r1.last_state() or {}).get("status") == "arrived", 60.0, "robot1 arriving")
    p1 = r1.sim.status()["pose"]
    assert math.hypot(p1[0] - fleet.robots[0].sim.start_pose[0], p1[1] - fleet.robots[0].sim.start_pose[1]) > 0.6
    p2 = r2.sim.status()["pose"]
    assert math.hypot(p2[0] - p2_start[0], p2[1] - p2_start[1]) < 1e-3  # robot2 never moved
    assert all(abs(v) < 1e-9 for tw in r2.twists_after(t0) for v in tw)  # only its stop's zeros
