"""End-to-end (a): the default log replayed over Zenoh -> live map -> typed command -> trajectory on the bus.

One runtime (mapping, grounding, planner, control nodes in this process on one loopback bus,
as `mapg run`) is fed by `mapg replay logs/default.mcap --rate 8` in a subprocess; a second
session (the probe) types commands and decodes what comes back. The trajectory (sampled at
100 Hz for this test) is checked against the robot's limits, for collisions on the costmap of
the /map it was planned on with the 0.44 m footprint, and for ending at the goal pose.
"""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest

from tests.conftest import REPO, free_port

LOG = REPO / "logs" / "default.mcap"
DT = 0.01  # 100 Hz


@pytest.fixture(scope="module")
def rig():
    from mapg_robot.bench.motion_live import LiveRig
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    cfg.bus.domain_id = 30
    cfg.trajectory.sample_hz = 100.0  # the test reads ruckig's own samples at 100 Hz
    cfg.control.max_tracking_error_m = 5.0  # the replayed robot does not move: keep following until stopped
    # a machine shared by parallel jobs misses 100-300 ms now and then; these tests are about the data flow
    # (the control node shares this process with the others here, unlike in `mapg run`: a late tick is
    # counted and re-timed anyway; only a 1 s stall cancels)
    cfg.control_node.deadline_hard_s, cfg.control.stale_after_s = 1.0, 1.0
    switch = __import__("sys").getswitchinterval()
    rig = LiveRig(cfg, f"tcp/127.0.0.1:{free_port()}")
    try:
        rig.start()
        rig.replay(LOG, rate=8.0)
        rig.wait_ready(timeout_s=300.0)  # the mapping node drains its queue: slow on a loaded 2-core box, never stuck
        yield rig
    finally:
        rig.close()
        __import__("sys").setswitchinterval(switch)  # Node.start lowers it process-wide


def _arrays(msg):
    from mapg_robot.msgs.trajectory import multidof_trajectory_to_arrays

    return multidof_trajectory_to_arrays(msg, "base")


def _latest_map(rig, before_s: float):
    maps = [m for t, m in rig.inbox["map"].items() if t <= before_s]
    assert maps, "no /map reached the probe before the trajectory"
    return maps[-1]


def _check_trajectory(rig, out, footprint_m: float = 0.44) -> np.ndarray:
    """Limits at 100 Hz, continuity, collisions on the /map it was planned on, the end at the goal; the poses."""
    from mapg_robot.motion.costmap import Costmap

    base = rig.cfg.robot.base
    t, pose, vel, acc = _arrays(out.trajectory)
    assert len(t) > 10 and np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 1.25 * DT + 1e-6)  # the end: exact
    eps = 1e-6
    speed = np.hypot(vel[:, 0], vel[:, 1])
    assert speed.max() <= base.linear.velocity + eps, speed.max()
    assert np.abs(vel[:, 2]).max() <= base.angular.velocity + eps
    assert np.hypot(acc[:, 0], acc[:, 1]).max() <= base.linear.acceleration + eps
    assert np.abs(acc[:, 2]).max() <= base.angular.acceleration + eps
    dt = np.diff(t)[:, None]
    jerk = np.diff(acc, axis=0) / dt  # finite differences of a jerk-limited acceleration never exceed the bound
    assert np.hypot(jerk[:, 0], jerk[:, 1]).max() <= base.linear.jerk * (1 + 1e-3) + eps
    assert np.abs(jerk[:, 2]).max() <= base.angular.jerk * (1 + 1e-3) + eps
    # continuous: every step is covered by the velocities around it
    step = np.hypot(*np.diff(pose[:, :2], axis=0).T)
    assert np.all(step <= np.maximum(speed[:-1], speed[1:]) * dt[:, 0] + 1e-3)
    assert np.all(np.abs(np.diff(pose[:, 2])) <= base.angular.velocity * dt[:, 0] + 1e-6)
    # collision-free with the footprint on the map the planner had (the grid does not change after the replay)
    grid_msg = _latest_map(rig, out.sent_s)
    cm = Costmap.from_msg(grid_msg, **rig.cfg.planner.costmap_kwargs())
    clearance = cm.clearance(pose[:, :2])
    # The replayed robot may stand closer than the footprint to a mapped obstacle (the planner's start
    # escape): from there it may only move away, and once clear it must stay clear.
    clear = clearance >= footprint_m
    assert clear.any(), f"the trajectory never gets {footprint_m} m clear (best {clearance.max():.3f} m)"
    k = int(np.argmax(clear))
    assert np.all(clearance[:k] >= clearance[0] - 0.02), "escaping from the start, the trajectory moved closer"
    assert clearance[k:].min() >= footprint_m, f"the trajectory comes within {clearance[k:].min():.3f} m of an obstacle"
    # starts at rest where the robot is, ends at rest on the planned goal
    assert np.allclose(pose[0], out.plan["start_xyyaw"], atol=1e-3)
    assert np.allclose(vel[[0, -1]], 0.0, atol=1e-6)
    gx, gy, gyaw = out.plan["goal_xyyaw"]
    assert math.hypot(pose[-1, 0] - gx, pose[-1, 1] - gy) < 0.01
    assert abs(math.remainder(pose[-1, 2] - gyaw, math.tau)) < math.radians(1.0)
    return pose


def test_typed_command_yields_a_safe_trajectory_to_the_fridge(rig):
    from mapg_robot.msgs.geometry import ns_from_stamp
    from mapg_robot.msgs.nav import occupancy_grid_to_numpy

    out = rig.send("go to the fridge")  # plain text on /mapg/command, as `ros2 topic pub` would
    assert out.result is not None, "no grounding result on /mapg/grounding/result"
    res = out.result
    assert res["status"] == "grounded" and res["will_move"], res["message"]
    assert res["anchor"]["label"] == "fridge" and res["schema"] == "mapg-grounding-result/1"
    assert out.plan is not None and out.plan["status"] in ("planned", "fallback"), out.plan
    assert out.plan["command_id"] == res["command_id"] and out.plan["goal_stamp_ns"] == res["stamp_ns"]
    assert out.trajectory is not None
    print(f"fridge: command -> trajectory {1e3 * out.latency_s:.0f} ms, plan {out.plan['plan_ms']:.0f} ms, "
          f"smooth {out.plan['smooth_ms']:.1f} ms, {out.plan['length_m']:.2f} m in {out.plan['duration_s']:.1f} s; "
          f"grounding {res['elapsed_ms']} ms {res['timings_ms']}, planner total {out.plan['total_ms']} ms")
    pose = _check_trajectory(rig, out)

    # the goal: the grounding's nav pose (the first candidate), near the fridge of the live graph
    assert out.plan["goal_index"] == 0 and np.allclose(out.plan["goal_xyyaw"], res["nav_pose"], atol=1e-3)
    graph = json.loads(rig.probe.query(rig.cfg.mapping_node.graph_key, timeout_s=5))
    fridge = next(o for o in graph["objects"] if o["id"] == res["anchor"]["id"])
    d_fridge = math.hypot(pose[-1, 0] - fridge["center"][0], pose[-1, 1] - fridge["center"][1])
    print(f"the base stops {d_fridge:.2f} m from the fridge's centre")
    assert d_fridge < rig.cfg.verifier.max_nav_distance_m  # "to the fridge": the nav pose of a point near it
    # goal pose and density went out with the command's stamp; the density peaks at 100
    stamp = res["stamp_ns"]
    gp = rig.inbox["goal_pose"].wait_for(lambda t, m: ns_from_stamp(m.header.stamp) == stamp, 2.0)
    dens = rig.inbox["density"].wait_for(lambda t, m: ns_from_stamp(m.header.stamp) == stamp, 2.0)
    assert gp is not None and dens is not None
    assert math.hypot(gp[1].pose.position.x - res["nav_pose"][0], gp[1].pose.position.y - res["nav_pose"][1]) < 1e-3
    grid, _, _ = occupancy_grid_to_numpy(dens[1])
    assert grid.max() == 100 and grid.min() >= 0


def test_command_queryable_answers_with_the_grounding_result(rig):
    from mapg_robot.msgs.geometry import ns_from_stamp

    t0 = time.perf_counter()
    reply = json.loads(rig.probe.query(rig.cfg.grounding_node.command_key, "go two meters in front of the sofa",
                                       timeout_s=10))
    assert reply["status"] == "grounded" and reply["source"] == "query" and reply["will_move"], reply["message"]
    assert reply["anchor"]["label"] == "sofa" and reply["command_id"] and len(reply["candidates"]) >= 1
    plan = rig.inbox["plan"].wait_for(lambda t, m: json.loads(m.data).get("command_id") == reply["command_id"], 10)
    assert plan is not None
    pdoc = json.loads(plan[1].data)
    traj = rig.inbox["trajectory"].wait_for(
        lambda t, m: t >= t0 and ns_from_stamp(m.header.stamp) == pdoc["trajectory_stamp_ns"], 10)
    assert traj is not None and pdoc["status"] in ("planned", "fallback")
    from mapg_robot.bench.motion_live import Outcome

    _check_trajectory(rig, Outcome("sofa", reply, pdoc, traj[1], t0, traj[0] - t0))
    # two meters in front of the sofa: the goal point 2 m from the sofa's box
    goal = np.array(reply["goal_xyz"][:2])
    graph = json.loads(rig.probe.query(rig.cfg.mapping_node.graph_key, timeout_s=5))
    sofa = next(o for o in graph["objects"] if o["id"] == reply["anchor"]["id"])
    assert 1.2 < float(np.linalg.norm(goal - np.array(sofa["center"][:2]))) < 3.2


def test_unknown_object_and_garbage_get_one_sentence_and_no_motion(rig):
    n_plans = len(rig.inbox["plan"].items())
    for text, status in (("go to the giraffe", "clarification"), ("blorp zzz", "error")):
        reply = json.loads(rig.probe.query(rig.cfg.grounding_node.command_key, text, timeout_s=10))
        assert reply["status"] == status and not reply["will_move"] and reply["message"], reply
    time.sleep(0.3)
    assert len(rig.inbox["plan"].items()) == n_plans  # nothing was planned


def test_new_command_preempts_and_stop_sends_a_zero_twist_at_once(rig):
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg, string_msg

    # the replay is over: the probe stands in for localisation, the robot standing where it was mapped last
    last = rig.inbox["pose"].items()[-1][1].pose
    yaw = 2 * math.atan2(last.orientation.z, last.orientation.w)
    pub = rig.probe.publisher(rig.cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
    done = threading.Event()

    def poses():
        while not done.is_set():
            pub.publish(pose_stamped_msg(se2_matrix(last.position.x, last.position.y, yaw), time.time_ns(), "map"))
            done.wait(0.02)

    th = threading.Thread(target=poses, daemon=True)
    t_feed = time.time_ns()
    th.start()
    try:
        readers = [rig.runtime.nodes[n].pose for n in ("planner", "control")]  # both have a pose of this feed
        end = time.monotonic() + 10.0
        while any(r.latest is None or r.latest.recv_ns < t_feed for r in readers) and time.monotonic() < end:
            time.sleep(0.01)
        out = rig.send("go to the fridge")
        assert out.trajectory is not None, out.plan or out.result
        moving = rig.cmd_vel.wait_for(lambda t, m: t > out.sent_s and (abs(m.linear.x) + abs(m.linear.y)
                                                                        + abs(m.angular.z)) > 0.01, 5.0)
        assert moving is not None, "the control node never drove the base"
        # a new command mid-motion: planned from the motion the base is in, followed at once
        nxt = rig.send("go two meters in front of the sofa")
        assert nxt.trajectory is not None, nxt.plan or nxt.result
        assert np.linalg.norm(nxt.plan["start_velocity"][:2]) > 0.0, nxt.plan
        _, _, vel, _ = _arrays(nxt.trajectory)
        assert np.allclose(vel[0], nxt.plan["start_velocity"], atol=1e-3)
        stamp = nxt.plan["trajectory_stamp_ns"]
        following = rig.inbox["state"].wait_for(lambda t, m: json.loads(m.data)["trajectory_stamp_ns"] == stamp
                                                and json.loads(m.data)["status"] == "following", 2.0)
        assert following is not None
        t_stop = time.perf_counter()
        rig.command_pub.publish(string_msg("stop"))
        zero = rig.cmd_vel.wait_for(lambda t, m: t > t_stop and m.linear.x == m.linear.y == m.angular.z == 0.0, 2.0)
        assert zero is not None, "no zero Twist after stop"
        print(f"stop -> zero Twist on /cmd_vel after {1e3 * (zero[0] - t_stop):.1f} ms")
        from tests.test_node_runtime import ticks_pass

        ticks_pass(rig.runtime.nodes["control"])
        after = [m for t, m in rig.cmd_vel.items() if t > zero[0]]
        assert all(m.linear.x == m.linear.y == m.angular.z == 0.0 for m in after)  # and it stays stopped
        state = rig.inbox["state"].wait_for(lambda t, m: t > t_stop and json.loads(m.data)["status"] == "stopped", 2)
        assert state is not None
    finally:
        done.set()
        th.join(1.0)
        pub.close()
