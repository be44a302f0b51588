"""Issue 17: the split deployment with a live edge (bench/deploy_edge.py, `Deployment(..., edge="live")`).

configs/deploy/edge.yaml's recipe run for real, the robot's link shaped like Wi-Fi (bench/netns.py): the
robot runs its router, `mapg sim --live`, `mapg node control` and `mapg node compress`; the edge its own
router (connected to the robot's), `mapg node republish` and `mapg run --nodes mapping,grounding,planner`
as that router's clients; the operator the consoles' client. No GT map, no localiser: the pose the robot's
control node follows is the edge mapping node's. Open profile (the secure one: tests/test_secure_deploy_edge.py).
Each host has its own /dev/shm, so Zenoh cannot hand payloads over in shared memory between hosts: every
byte crosses the link. Waits poll events with deadlines; an outage is held for its length by design.
"""

from __future__ import annotations

import math
import time

import pytest

from mapg_robot.bench.netns import netns_unavailable

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")

#: seed 7's hall, clear of its walls, a metre of hall ahead and behind (bench/robots.HALL_POSES)
START = (2.6, 4.97, 0.0)
RGB, DEPTH = "/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered"


def _cfg(name: str):
    from mapg_robot.config.app import load_config

    from tests.conftest import REPO

    return load_config(REPO / "configs" / "deploy" / f"{name}.yaml", environ={})


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from mapg_robot.bench.deploy import Deployment
    from mapg_robot.bench.deploy_edge import warm_up_drive

    with Deployment(tmp_path_factory.mktemp("deploy_edge"), edge="live", start_pose=START) as d:
        print(f"\nrobot link: {d.shaping.note}")
        warm_up_drive(d)  # teleop from the console, ahead and back: the map covers the metre ahead and behind
        r = d.command("go one meter forward")  # warm-up: the grounding node's first query builds its caches
        if r.get("moving") is not None:
            _ended(d, r)
        d.stop()
        d.settle(30.0)
        yield d
    from mapg_robot.bench.deploy_edge import edge_router_exit

    assert edge_router_exit(d) is None, edge_router_exit(d)  # the link emulator ends last (bench/netns.py)


def _truth(site) -> list[float]:
    t = time.monotonic()
    site.base.send("speed")
    ev = site.base.wait_for(lambda e: e["ev"] == "speed" and e["t"] > t and "pose" in e, 10.0)
    assert ev is not None, "the simulator did not answer"
    return ev["pose"]


def _ended(site, r: dict, timeout_s: float = 60.0) -> dict | None:
    return site.base.wait_for(lambda e: e["ev"] == "state" and e["t"] > r["traj"]
                              and e["status"] in ("arrived", "stopped", "cancelled", "diverged"), timeout_s)


def test_the_camera_crosses_compressed_and_the_edge_maps_from_it(site):
    """compress -> link -> edge router -> republish: the raw Images come back on /edge/<topic> with the robot's
    size and encoding; the scans and odometry cross at the robot's rate; the raw camera does not cross (the
    edge's interface receives less than half its bytes beyond what the metered topics account for), while an
    edge subscriber to the raw topic does pull it over (the negative control)."""
    from mapg_robot.bench.deploy_edge import count, crossing_topics, topic_meter

    crossing = crossing_topics(_cfg("edge"))
    prefix = _cfg("edge").compress.edge_prefix
    robot = topic_meter(site, [RGB, DEPTH, "/scan_left", "/scan_right", "/odom"], host="robot")
    edge = topic_meter(site, crossing + [prefix + RGB, prefix + DEPTH])
    at_robot, at_edge = count(robot, 10.0), count(edge, 10.0, site)
    robot.end()
    edge.end()
    print("\nraw camera on the robot (kB/s): "
          + ", ".join(f"{t} {at_robot['topics'][t][1] / 1e3:.1f}" for t in (RGB, DEPTH)))
    print(f"link {at_edge['link_bytes_s'] / 1e3:.1f} kB/s; per topic at the edge (kB/s): "
          + ", ".join(f"{k} {v[1] / 1e3:.1f}" for k, v in at_edge["topics"].items()))
    for raw in (RGB, DEPTH):
        assert at_edge["images"].get(prefix + raw) == at_robot["images"][raw], (at_edge["images"], at_robot["images"])
    for t in ("/scan_left", "/scan_right", "/odom"):  # full rate, untouched
        assert at_edge["topics"][t][0] >= 0.8 * at_robot["topics"][t][0], (t, at_edge["topics"], at_robot["topics"])
    for t in (RGB + "/compressed", DEPTH + "/compressedDepth"):
        assert at_edge["topics"].get(t, [0])[0] > 0, (t, at_edge["topics"])
    raw_bytes_s = at_robot["topics"][RGB][1] + at_robot["topics"][DEPTH][1]
    accounted = sum(v[1] for k, v in at_edge["topics"].items() if k in crossing)
    unaccounted = at_edge["link_bytes_s"] - accounted
    assert unaccounted < 0.5 * raw_bytes_s, (at_edge["link_bytes_s"], accounted, raw_bytes_s)
    # the negative control: a subscriber to the raw name on the edge pulls the raw stream over the link
    puller = topic_meter(site, [RGB])
    try:
        pulled = count(puller, 10.0, site)
    finally:
        puller.end()
    print(f"with a raw subscriber on the edge: link {pulled['link_bytes_s'] / 1e3:.1f} kB/s "
          f"(raw {RGB} {at_robot['topics'][RGB][1] / 1e3:.1f} kB/s on the robot)")
    assert pulled["link_bytes_s"] - at_edge["link_bytes_s"] > 0.5 * at_robot["topics"][RGB][1], pulled


def test_the_edge_maps_localise_the_robot_and_a_typed_command_drives_it(site):
    """The mapping node's pose reaches the robot (the control node follows it) and the console has its map;
    'go one meter forward' typed on the operator's console is grounded and planned on the edge's live map and
    the simulated base ends where the trajectory ends (the map frame is the start pose's: mapping.start_pose
    is not set in configs/deploy/edge.yaml). The warm-up's 'forward' left the base a metre ahead, turned to
    face the start (the goal heading faces back along the way), so this one drives it back over the metre the
    warm-up drive mapped, clear of the hall's far end (where the collision monitor may hold it)."""
    from mapg_robot.bench.deploy_edge import view

    poses = [e for e in site.base.events if e["ev"] == "pose"]
    assert poses and poses[-1]["frame"] == "map" and poses[-1]["age_s"] < 1.0, poses[-3:]
    v = view(site)
    assert v is not None and v["map"] is not None and v["map"]["frame"] == "map", v
    from mapg_robot.bench.deploy_edge import full_drive

    before = _truth(site)
    stale = []
    for _attempt in range(3):  # the edge silent for longer than an outage (its mapping process held up on
        drive = full_drive(site, "go one meter forward")  # a loaded box) stops the base for good: the operator repeats
        r = drive["command"]
        states = [(e["status"], e["reason"]) for e in site.base.after(r["sent"], "state")]
        assert r["reply"] is not None and r["reply"]["status"] == "grounded", (r, states)
        assert r.get("traj") is not None and r.get("moving") is not None, (r, states)
        print(f"command -> trajectory on the robot {r['traj'] - r['sent']:.3f} s, plan {r['plan']}; stale stops "
              f"{drive['stale']}, replanned {drive['replans']}")
        stale.append(drive["stale"])
        if drive["end"] != "stale":
            break
        site.settle(30.0)
    states = [(e["status"], e["reason"]) for e in site.base.after(r["sent"], "state")]
    print(f"stale stops per attempt: {stale}")
    assert drive["end"] == "arrived", (drive["end"], drive["reason"], states, stale)
    site.settle(30.0)
    after = _truth(site)
    traj = [e for e in site.base.after(r["sent"], "traj")][-1]  # the last (re)plan the robot followed
    c, s = math.cos(START[2]), math.sin(START[2])
    goal = (START[0] + c * traj["end"][0] - s * traj["end"][1], START[1] + s * traj["end"][0] + c * traj["end"][1])
    print(f"true pose {before} -> {after}, trajectory end in the world {goal}")
    assert math.dist(before[:2], after[:2]) > 0.3, (before, after)
    assert math.dist(goal, after[:2]) < 0.35, (goal, after)


def test_a_link_outage_stops_the_base_when_the_edge_localises_it(site):
    """The mapping node's pose crosses the link: cut it while the base drives, the base stops within the cmd
    timeout and nothing moves until a new command."""
    timeout = _cfg("robot").robot.base.cmd_timeout_s
    r = site.command("go one meter forward", timeout_s=60.0)
    assert r.get("moving") is not None, r
    out = site.outage(2.0, watch_s=2.0)
    print(f"outage 2 s: zero Twist {out['zero_s']} s after the cut, speed < 5 cm/s after {out['slow_s']} s")
    assert out["zero_s"] is not None and out["zero_s"] <= timeout, out
    assert out["replayed"] == 0 and out["speed_after"] is not None and out["speed_after"] < 0.01, out
    site.stop()
    assert site.settle(30.0)
