"""Every robot on the web console's map (console/fleet.py): a real headless Chromium on `mapg console
--web` (a subprocess) over loopback Zenoh through a router, two live simulated robots (/robot1,
/robot2: bench/fleet.py, each with its grounding, planner and control nodes on the same fixed site map,
the simulator's GT map) and a third robot, /robot3, replayed by this test on its own map.

The page draws /robot1 (selected: yellow, ringed) and /robot2 (cyan) with their names where their GT
poses are; /robot2 put elsewhere by its simulator is seen there while the console commands /robot1;
/robot3's map is not the site map, so it is listed with its pose and state and not drawn; selecting
/robot2 swaps the highlight. Waits are on events (page state, poses arriving), never fixed sleeps."""

from __future__ import annotations

import json
import math
import time

import pytest

from tests.console_browser import wait_js
from tests.console_rig import SHOTS, chromium_page, need_chromium, web_console

DOMAIN = 37
CAP_S = 60.0  # a cap for a loaded 2-core box, not a timing assertion
ROBOT3_POSE = (1.25, 2.5, math.pi / 2)
ROBOT2_MOVED = (7.0, 4.8, math.pi)  # seed 7's hall, clear of its walls


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    need_chromium()
    from mapg_robot.bench.fleet import Fleet
    from mapg_robot.bench.robots import HALL_POSES
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    with Fleet(cfg, 2, localisation="gt", processes=False, gt_dir=tmp_path_factory.mktemp("gt"),
               start_poses=HALL_POSES[:2], domain_id=DOMAIN) as fleet:
        fleet.wait_ready(120.0)
        yield fleet


class Robot3:
    """A robot of another site map, replayed: its presence, its own map, a pose and a control state."""

    def __init__(self, fleet, pose_topic: str):
        import numpy as np

        from mapg_robot.bus.keys import LATCHED_QOS
        from mapg_robot.bus.presence import declare_presence
        from mapg_robot.msgs.geometry import se2_matrix
        from mapg_robot.msgs.nav import occupancy_grid_msg, pose_stamped_msg, string_msg

        cfg = fleet.robots[0].cfg
        self.bus = fleet.bus.in_namespace("/robot3")
        grid = np.zeros((40, 60), np.int8)
        grid[0, :] = grid[-1, :] = 100
        self.map_pub = self.bus.publisher(cfg.mapping_node.map_topic, "nav_msgs/msg/OccupancyGrid", LATCHED_QOS)
        self.map_pub.publish(occupancy_grid_msg(grid, 0.05, (0.0, 0.0), time.time_ns(), "map"))
        self.pose_pub = self.bus.publisher(pose_topic, "geometry_msgs/msg/PoseStamped")
        self.state_pub = self.bus.publisher(cfg.control_node.state_topic, "std_msgs/msg/String")
        self.presence = declare_presence(self.bus, "control")  # now the console lists it and subscribes
        assert self.pose_pub.wait_for_subscribers(30.0) and self.state_pub.wait_for_subscribers(30.0)
        self.pose_pub.publish(pose_stamped_msg(se2_matrix(*ROBOT3_POSE), time.time_ns(), "map"))
        self.state_pub.publish(string_msg(json.dumps({"status": "idle", "reason": "no goal yet"})))

    def close(self) -> None:
        self.bus.close()


def _drawn(page) -> dict:
    return {d["namespace"]: d for d in page.evaluate("window.mapgFleetDrawn")}


def _fleet(page) -> dict:
    return {r["namespace"]: r for r in page.evaluate("window.mapgFleet.robots")}


def _pixel(page, x: float, y: float) -> list[int]:
    return page.evaluate(f"""(() => {{ const cv = document.getElementById('map'), d = window.devicePixelRatio || 1;
        return Array.from(cv.getContext('2d').getImageData(Math.round({x} * d), Math.round({y} * d), 1, 1).data); }})()""")


def test_the_console_draws_every_robot_on_the_site_map_and_lists_the_others(site):
    r1, r2 = site.robots
    gt_topic = r1.cfg.mapping_node.pose_topic  # the GT pose is these robots' map pose
    env = {"MAPG_ROBOT__NAMESPACE": "/robot1", "MAPG_MAPPING_NODE__POSE_TOPIC": gt_topic}
    with web_console(r1.cfg.bus.connect[0], DOMAIN, env) as url, chromium_page(url) as (page, errors):
        robot3 = Robot3(site, gt_topic)
        try:
            wait_js(page, "window.mapgFleetDrawn.length === 2 && window.mapgFleet.robots.length === 3 && "
                    "window.mapgFleet.robots.every((r) => r.pose)", CAP_S, "two robots drawn, three listed")
            drawn, fleet = _drawn(page), _fleet(page)
            assert set(drawn) == {"/robot1", "/robot2"} and drawn["/robot1"]["selected"] and not drawn["/robot2"]["selected"]
            assert fleet["/robot2"]["same_map"] and fleet["/robot1"]["map_id"] == fleet["/robot2"]["map_id"]
            assert not fleet["/robot3"]["same_map"] and fleet["/robot3"]["map_id"] != fleet["/robot1"]["map_id"]
            for r in (r1, r2):  # where the simulator has them
                x, y, yaw = r.sim.status()["pose"]
                px = fleet[r.ns]["pose"]
                assert math.hypot(px[0] - x, px[1] - y) < 0.05 and abs(math.remainder(px[2] - yaw, math.tau)) < 0.05
            # on the canvas: robot2's cyan arrow at its pose, the selected robot's yellow one at robot1's
            d2, d1 = drawn["/robot2"], drawn["/robot1"]
            c2, c1 = _pixel(page, d2["x"], d2["y"]), _pixel(page, d1["x"], d1["y"])
            assert c2[2] > 200 and c2[0] < 150, c2  # #5fd3ff
            assert c1[0] > 200 and c1[1] > 150 and c1[2] < 100, c1  # #ffcc00
            shown = page.evaluate("window.mapgView.labelsShown")
            assert "robot1" in shown and "robot2" in shown and "robot3" not in shown
            # the robot list: each robot's state and pose; robot3 on its own map, not drawn
            items = {ns: page.inner_text(f"#fleet li[data-robot='{ns}']") for ns in ("/robot1", "/robot2", "/robot3")}
            assert "commanding" in items["/robot1"] and "on this map" in items["/robot2"]
            assert "own map, not drawn" in items["/robot3"] and "idle" in items["/robot3"]
            assert f"x {ROBOT3_POSE[0]:.2f} y {ROBOT3_POSE[1]:.2f} facing 90°" in items["/robot3"], items["/robot3"]

            # robot2 moves (its simulator puts it 1.4 m along the hall, turned round: no planner's timing in the
            # way on a loaded box): the console commanding robot1 shows it there, on the canvas too
            r2.sim.reset(ROBOT2_MOVED)
            wait_js(page, f"(() => {{ const r = window.mapgFleet.robots.find((r) => r.namespace === '/robot2');"
                    f" return r && r.pose && Math.hypot(r.pose[0] - {ROBOT2_MOVED[0]}, r.pose[1] - {ROBOT2_MOVED[1]}) < 0.05"
                    f" && window.mapgFleetDrawn.some((d) => d.namespace === '/robot2'); }})()", CAP_S,
                    "robot2 seen where it is now")
            moved = _fleet(page)["/robot2"]["pose"]
            assert abs(math.remainder(moved[2] - ROBOT2_MOVED[2], math.tau)) < 0.05, moved
            d2 = wait_js(page, f"window.mapgFleetDrawn.find((d) => d.namespace === '/robot2' && "
                         f"Math.hypot(d.x - {d2['x']}, d.y - {d2['y']}) > 10)", CAP_S, "robot2 redrawn")
            c2 = _pixel(page, d2["x"], d2["y"])
            assert c2[2] > 200 and c2[0] < 150, c2
            assert (r1.last_state() or {}).get("status") not in ("following", "moving")  # robot1 untouched
            page.screenshot(path=str(SHOTS / "console_fleet.png"))

            # selecting robot2: it is the highlighted one now, robot1 drawn as another robot of the site
            page.select_option("#robot", "/robot2")
            wait_js(page, "window.mapgFleet.selected === '/robot2' && window.mapgFleetDrawn.length === 2 && "
                    "window.mapgFleetDrawn.find((d) => d.namespace === '/robot2').selected && "
                    "!window.mapgFleetDrawn.find((d) => d.namespace === '/robot1').selected", CAP_S, "robot2 highlighted")
            assert "commanding" in page.inner_text("#fleet li[data-robot='/robot2']")
            assert "on this map" in page.inner_text("#fleet li[data-robot='/robot1']")
            assert not errors, errors
        finally:
            robot3.close()


def test_a_maps_id_is_its_frame_and_cells_not_its_stamp():
    import numpy as np

    from mapg_robot.console.fleet import map_id

    g = np.zeros((30, 40), np.int8)
    g[3, 4] = 100
    base = map_id("map", 0.05, (-1.0, 2.0), g)
    assert map_id("map", 0.05, (-1.0, 2.0), g.copy()) == base  # the same site map, republished
    h = g.copy()
    h[5, 5] = 100
    assert len({base, map_id("map", 0.05, (-1.0, 2.0), h), map_id("site", 0.05, (-1.0, 2.0), g),
                map_id("map", 0.05, (-1.0, 2.05), g), map_id("map", 0.1, (-1.0, 2.0), g),
                map_id("map", 0.05, (-1.0, 2.0), g.reshape(40, 30))}) == 6
