"""End-to-end: the collision monitor (issue 14 item 3) on the live simulator over real Zenoh loopback.

`mapg_robot.bench.collision.CollisionRig`: `ClosedLoop` with ground-truth localisation (the map is
the world as it was at the start, so a box dropped in afterwards is in no map), the simulator in this
process, the control node in its own with `collision_monitor.enabled` and its default zones and
sources (/scan_left, /scan_right, the head depth camera). The robot drives straight trajectories
down seed 7's hallway. Every wait polls the state with a deadline; true clearances and collisions
come from the simulator's ground truth.
"""

from __future__ import annotations

import math

import pytest

from mapg_robot.bench.collision import CollisionRig

SPEED = 0.5


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    from mapg_robot.config.app import load_config

    with CollisionRig(load_config(None), tmp_path_factory.mktemp("gt"), domain_id=64) as r:
        yield r


def actions(states) -> list[str]:
    return [(s.get("collision") or {}).get("action") for s in states]


def cruising(rig) -> None:
    rig.wait_for(lambda: rig.status()["speed"] > 0.9 * SPEED, 20.0, "the robot at cruise speed")


def end_of_drive(rig, n: int, timeout_s: float = 40.0) -> dict:
    """The first control state after the drive from state `n` on that is not `following` any more."""
    def end():
        states = rig.states_since(n)
        k = next((i for i, s in enumerate(states) if s["status"] == "following"), None)
        return None if k is None else next((s for s in states[k:] if s["status"] != "following"), None)
    return rig.wait_for(end, timeout_s, "the end of the drive")


def not_the_monitor(end: dict) -> bool:
    """The drive ended as planned, or for a reason of the loaded box that is not the monitor's (the
    follower's stale localisation: the pose topic came late); the monitor's own verdicts are checked
    from the collision records."""
    return end["status"] == "arrived" or (end["status"] == "stale" and "localisation" in end["reason"])


def at_rest(rig) -> bool:
    return rig.status()["speed"] < 1e-3


def test_a_normal_drive_in_open_space_passes_untouched(rig):
    rig.reset()
    n = rig.drive(2.0, SPEED)
    end = end_of_drive(rig, n)
    assert not_the_monitor(end), end["reason"]
    seen = [a for a in actions(rig.states_since(n)) if a is not None]
    assert seen and set(seen) == {"pass"}, seen
    assert end["collision"]["counts"]["pass"] > 0
    assert rig.status()["collisions"] == 0


def test_a_box_dropped_in_the_path_stops_the_robot_before_contact(rig):
    rig.reset()
    c0 = rig.status()["collisions"]
    n = rig.drive(4.0, SPEED)
    cruising(rig)
    rig.box_ahead(gap_m=0.8)  # the map knows nothing of it: only the monitor stands between it and the base
    rig.edit({"op": "mark"})
    rig.wait_for(lambda: any(a in ("approach", "stop") for a in actions(rig.states_since(n))), 10.0,
                 "the monitor to limit the command")
    rig.wait_for(lambda: at_rest(rig) and rig.last_state()["status"] != "following", 30.0, "the robot stopped")
    st = rig.status()
    print(f"\nstopped {st['min_clearance_m'] * 100:.1f} cm before the box (true clearance beyond the footprint)")
    assert st["collisions"] == c0
    assert st["min_clearance_m"] >= 0.05
    limited = [s["collision"] for s in rig.states_since(n) if (s.get("collision") or {}).get("action") == "approach"]
    assert limited and all(math.hypot(*c["cmd_out"][:2]) <= math.hypot(*c["cmd_in"][:2]) + 1e-9 for c in limited)
    assert limited[-1]["source"] in ("scan_left", "scan_right", "head_depth")


def test_the_slowdown_zone_reduces_speed_beside_a_box(rig):
    rig.reset()
    c0 = rig.status()["collisions"]
    # a box 6 cm to the left of the footprint's path: inside the slowdown zone's 10 cm, clear of the
    # stop zone and the approach footprint (+2 cm): the robot passes it at half speed
    rig.box_ahead(gap_m=0.9, depth_m=0.3, width_m=0.2, lateral_m=rig.cfg.robot.base.footprint_radius + 0.06 + 0.1)
    n = rig.drive(3.0, SPEED)
    slow = rig.wait_for(lambda: [s["collision"] for s in rig.states_since(n)
                                 if (s.get("collision") or {}).get("action") == "slowdown"
                                 and math.hypot(*s["collision"]["cmd_in"][:2]) > 0.2], 30.0,
                        "the slowdown zone to act while driving")
    c = slow[0]
    assert c["polygon"] == "slowdown" and c["ratio"] == pytest.approx(0.5)
    assert math.hypot(*c["cmd_out"][:2]) == pytest.approx(0.5 * math.hypot(*c["cmd_in"][:2]), rel=1e-3, abs=5e-5)
    assert math.hypot(*c["cmd_out"][:2]) < math.hypot(*c["cmd_in"][:2])
    end = end_of_drive(rig, n)
    assert not_the_monitor(end), end["reason"]  # slowed, not stopped
    assert rig.status()["collisions"] == c0


def test_a_muted_lidar_stops_the_robot(rig):
    rig.reset()
    n = rig.drive(3.0, SPEED)
    cruising(rig)
    x0 = rig.status()["pose"][0]
    rig.edit({"op": "mute", "topic": "/scan_left"})

    def stopped_for_the_lidar():
        stop = next((c for c in (s.get("collision") or {} for s in rig.states_since(n))
                     if c.get("action") == "stop" and c.get("source") == "scan_left"), None)
        if stop is None and rig.last_state()["status"] not in ("following", "idle"):
            rig.drive(1.0, SPEED)  # the follower ended for another reason first (a late pose): drive again
        return stop

    stop = rig.wait_for(stopped_for_the_lidar, 30.0, "the monitor to stop for the quiet lidar")
    assert stop["source"] == "scan_left" and "/scan_left" in stop["reason"] and stop["cmd_out"] == [0.0, 0.0, 0.0]
    rig.wait_for(lambda: at_rest(rig), 10.0, "the robot at rest")
    assert rig.status()["pose"][0] - x0 < 2.0  # stopped well short of the trajectory's end
    rig.edit({"op": "mute", "topic": "/scan_left", "muted": False})
