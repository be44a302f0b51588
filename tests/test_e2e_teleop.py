"""End-to-end: teleop moves the simulated AI Worker, and the collision monitor stops teleop too.

`CollisionRig` (the live simulator in this process, the control node in its own with the collision
monitor on, ground-truth localisation, over real Zenoh loopback). A console's `TeleopSender`
publishes forward intent on control_node.teleop_topic at console.teleop_hz, as the keys do; the
simulator's true pose shows the robot driving, and a box dropped ahead stops it with room to spare.
Every wait polls with a deadline.
"""

from __future__ import annotations

import math
import threading

import pytest

from mapg_robot.bench.collision import CollisionRig


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    from mapg_robot.config.app import load_config

    cfg = load_config(None)
    cfg.console.teleop_linear_mps = 0.4
    with CollisionRig(cfg, tmp_path_factory.mktemp("gt"), domain_id=65) as r:
        yield r


def test_held_teleop_drives_the_simulated_robot_and_the_monitor_stops_it_at_a_box(rig):
    from mapg_robot.console.teleop import TeleopSender

    rig.reset()
    c0 = rig.status()["collisions"]
    sender = TeleopSender(rig.loop.bus, rig.cfg)
    held, done = threading.Event(), threading.Event()
    held.set()

    def key_held() -> None:  # the page repeats the intent while the key is down
        while not done.wait(1.0 / rig.cfg.console.teleop_hz):
            sender.send(1.0 if held.is_set() else 0.0, 0.0, 0.0)

    pump = threading.Thread(target=key_held, daemon=True)
    pump.start()
    try:
        p0 = rig.gt_poses[-1]
        rig.wait_for(lambda: rig.status()["speed"] > 0.2, 30.0, "the robot driving under teleop")
        assert rig.last_state()["teleop"]["active"]
        rig.wait_for(lambda: math.dist(rig.gt_poses[-1], p0) > 0.2, 20.0, "the robot to have moved 20 cm")
        n = len(rig.states)
        rig.box_ahead(gap_m=0.8)  # in no map: only the monitor stands between it and the base
        rig.wait_for(lambda: any((s.get("collision") or {}).get("action") in ("approach", "stop")
                                 for s in rig.states_since(n)), 10.0, "the monitor to limit teleop")
        rig.wait_for(lambda: rig.status()["speed"] < 1e-3, 30.0, "the robot stopped before the box")
        st = rig.status()
        print(f"\nteleop stopped {st['min_clearance_m'] * 100:.1f} cm before the box")
        assert st["collisions"] == c0 and st["min_clearance_m"] >= 0.05
        held.clear()  # key released
        rig.wait_for(lambda: not rig.last_state()["teleop"]["active"], 10.0, "teleop released")
    finally:
        done.set()
        pump.join(2.0)
        sender.send(0, 0, 0)
        sender.close()
