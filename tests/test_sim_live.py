"""`mapg sim --live`: the base kinematics core (known answers) and the live robot on a real Zenoh
loopback (Twist in -> true motion, timeout, limits, walls, sensor topics, odometry drift)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import typer

from mapg_robot.config.robot import BaseConfig, RobotConfig
from mapg_robot.config.sim import LiveConfig, NoiseConfig, SimConfig
from mapg_robot.errors import MapgError
from mapg_robot.sim.base_kinematics import (CommandQueue, Obstacles, PoseHistory, SimBase, integrate_twist,
                                            limit_velocity)
from mapg_robot.sim.odometry import WheelOdometry

from tests.conftest import REPO, free_port

DOMAIN = 30
LATENCY, TIMEOUT = 0.04, 0.5  # the live config's latency, the AI Worker's command timeout
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])


# ---------------------------------------------------------------- kinematics core (no I/O)
def test_command_queue_applies_latency_and_timeout():
    q = CommandQueue(latency_s=0.04, timeout_s=0.5)
    assert q.active(0.0) == ((0.0, 0.0, 0.0), False)
    q.push(1.0, (0.3, float("nan"), 0.1))
    assert q.active(1.03) == ((0.0, 0.0, 0.0), False)  # still on its way
    assert q.active(1.04) == ((0.3, 0.0, 0.1), True)  # NaN read as 0
    assert q.active(1.54) == ((0.3, 0.0, 0.1), True)
    assert q.active(1.55) == ((0.0, 0.0, 0.0), False)  # timed out
    q.push(2.0, (0.1, 0.0, 0.0))
    q.push(2.01, (0.2, 0.0, 0.0))
    assert q.active(2.05)[0] == (0.2, 0.0, 0.0) and q.received == 3
    q.push(3.0, (0.5, 0.0, 0.0))  # in flight when the sim is reset
    q.clear()
    assert q.active(3.1) == ((0.0, 0.0, 0.0), False) and q.received == 4


def test_velocity_and_acceleration_limits():
    base = BaseConfig()  # 1.5 m/s, 0.5 m/s^2; 1.7 rad/s, 1.5 rad/s^2
    assert limit_velocity((5.0, 0.0, 5.0), (0.0, 0.0, 0.0), 100.0, base) == pytest.approx((1.5, 0.0, 1.7))
    assert limit_velocity((3.0, 4.0, 0.0), (0.0, 0.0, 0.0), 100.0, base) == pytest.approx((0.9, 1.2, 0.0))
    assert limit_velocity((5.0, 0.0, -5.0), (0.0, 0.0, 0.0), 0.1, base) == pytest.approx((0.05, 0.0, -0.15))
    assert limit_velocity((0.0, 0.0, 0.0), (1.0, 0.0, 1.0), 0.1, base) == pytest.approx((0.95, 0.0, 0.85))
    diff = BaseConfig(kind="diff")
    assert limit_velocity((0.0, 1.0, 0.0), (0.0, 0.0, 0.0), 100.0, diff) == (0.0, 0.0, 0.0)


def test_twist_integration_is_exact_on_circles_and_sideways():
    half_turn = integrate_twist(np.zeros(3), (0.5, 0.0, 0.5), 2 * math.pi)  # radius 1 m
    assert half_turn == pytest.approx([0.0, 2.0, math.pi], abs=1e-12)
    assert integrate_twist(np.array([1.0, 1.0, math.pi / 2]), (0.0, 0.5, 0.0), 2.0) == pytest.approx([0.0, 1.0, math.pi / 2])
    steps = np.zeros(3)
    for _ in range(314):
        steps = integrate_twist(steps, (0.5, 0.0, 0.5), 0.01)
    assert steps == pytest.approx(integrate_twist(np.zeros(3), (0.5, 0.0, 0.5), 3.14), abs=1e-9)


def test_obstacle_clearance_is_signed_distance():
    for poly in (SQUARE, SQUARE[::-1]):  # either winding
        obs = Obstacles([poly, poly + [3.0, 0.0]])
        assert obs.clearance(np.array([2.0, 0.5])) == pytest.approx(1.0)
        assert obs.clearance(np.array([0.5, 0.75])) == pytest.approx(-0.25)
        assert obs.clearance(np.array([-1.0, 2.0])) == pytest.approx(math.sqrt(2))


def test_base_stops_at_a_wall_and_can_back_off():
    wall = Obstacles([np.array([[2.0, -5.0], [3.0, -5.0], [3.0, 5.0], [2.0, 5.0]])])
    base = SimBase(BaseConfig(), wall, 0.5, np.array([0.0, 0.0, 0.0]))
    blocked = [base.step((1.0, 0.0, 0.0), 0.01).blocked for _ in range(800)]
    assert blocked[-1] and sum(b and not a for a, b in zip(blocked, blocked[1:])) >= 1
    assert 1.5 - 1e-3 < base.pose[0] <= 1.5 and wall.clearance(base.pose) >= 0.5
    assert base.velocity[:2] == (0.0, 0.0)  # the translation stops at the contact
    base.step((0.0, 0.0, 1.0), 0.1)
    assert base.pose[2] > 0.0 and base.pose[0] <= 1.5  # turning in place is still possible
    res = [base.step((-0.5, 0.0, 0.0), 0.01) for _ in range(100)]
    assert not res[-1].blocked and base.pose[0] < 1.3


def test_wheel_odometry_exact_without_noise_and_drifts_with_it():
    exact = WheelOdometry(NoiseConfig(enabled=False), np.random.default_rng(0))
    noisy = WheelOdometry(NoiseConfig(), np.random.default_rng(1))
    for _ in range(314):
        exact.update(np.array([0.5, 0.0, 0.5]), 0.01)
        noisy.update(np.array([0.5, 0.0, 0.5]), 0.01)
    truth = integrate_twist(np.zeros(3), (0.5, 0.0, 0.5), 3.14)
    # the first step ramps from rest (midpoint rule): the whole run lags by half a step
    assert exact.pose == pytest.approx(integrate_twist(np.zeros(3), (0.5, 0.0, 0.5), 3.135), abs=1e-5)
    drift = np.linalg.norm(noisy.pose[:2] - truth[:2])
    assert 1e-4 < drift < 0.2
    rest = WheelOdometry(NoiseConfig(), np.random.default_rng(2))
    assert np.all(rest.update(np.zeros(3), 0.01) == 0.0)  # a base at rest measures zero


def test_pose_history_interpolates_and_keeps_a_window():
    h = PoseHistory(window_s=0.1, rate_hz=100)
    for k in range(1000):
        h.append(k * 0.01, np.array([k * 0.01, 0.0, 2.0 * k * 0.01]))
    assert h.pose_at(9.985)[0] == pytest.approx([9.985, 0.0, 19.97])
    assert h.pose_at(20.0)[0] == pytest.approx([9.99, 0.0, 19.98])  # clamped at the newest sample
    assert h.T_map_base(9.99)[:2, 3] == pytest.approx([9.99, 0.0])


# ---------------------------------------------------------------- the live robot on Zenoh loopback
class Rig:
    """A LiveSim running in a thread, a client bus, and recorders of what the client receives."""

    def __init__(self, tmp: Path):
        from mapg_robot.bus import Bus
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.sim.live import LiveSim

        endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.sim_bus = Bus(BusConfig(listen=[endpoint], multicast_scouting=False, domain_id=DOMAIN, node_name="sim"))
        self.bus = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=DOMAIN, node_name="client"))
        cfg = SimConfig(seed=7, live=LiveConfig(gt_dir=str(tmp), cmd_latency_s=LATENCY))
        self.sim = LiveSim(cfg, RobotConfig(), self.sim_bus)
        self.lock = threading.Lock()
        self.gt: list[tuple[float, float, float, float]] = []
        self.odom: list[tuple[float, float, float, float]] = []
        self.samples: dict[str, list] = {}
        self.bus.subscribe_any("**", self._on_any)
        self.bus.subscribe(cfg.live.ground_truth_topic, "geometry_msgs/msg/PoseStamped", self._on_pose)
        self.bus.subscribe("/odom", "nav_msgs/msg/Odometry", self._on_odom)
        self.cmd = self.bus.publisher("/cmd_vel", "geometry_msgs/msg/Twist")
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.sim.run, kwargs={"should_stop": self.stop.is_set}, daemon=True)
        self.thread.start()
        assert self.cmd.wait_for_subscribers(10.0)

    def _on_any(self, tk, info) -> None:
        with self.lock:
            self.samples.setdefault(tk.topic, []).append((tk, info))

    @staticmethod
    def _xyyaw(stamp, pose) -> tuple[float, float, float, float]:
        from mapg_robot.msgs.geometry import ns_from_stamp, pose_to_matrix, yaw_of

        T = pose_to_matrix(pose)
        return ns_from_stamp(stamp) * 1e-9, T[0, 3], T[1, 3], yaw_of(T)

    def _on_pose(self, msg, _info) -> None:
        with self.lock:
            self.gt.append(self._xyyaw(msg.header.stamp, msg.pose))

    def _on_odom(self, msg, _info) -> None:
        with self.lock:
            self.odom.append(self._xyyaw(msg.header.stamp, msg.pose.pose))

    def now(self) -> float:
        """Sim time (stamp, s) just after the last physics step: later samples follow any reset."""
        return self.sim.status().stamp_ns * 1e-9 + 1e-3

    def drive(self, twist: tuple[float, float, float], seconds: float, hz: float = 20.0) -> None:
        from mapg_robot.msgs.nav import twist_msg

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.cmd.publish(twist_msg(*twist))
            time.sleep(1.0 / hz)

    def track(self, which: str, t_from: float, t_to: float = math.inf) -> np.ndarray:
        """(N, 4) t, x, y, yaw (unwrapped) of the received ground truth or odometry in [t_from, t_to]."""
        with self.lock:
            rows = np.array(sorted(getattr(self, which)))
        rows = rows[(rows[:, 0] >= t_from) & (rows[:, 0] <= t_to)]
        rows[:, 3] = np.unwrap(rows[:, 3])
        return rows

    def close(self) -> None:
        self.stop.set()
        self.thread.join(10.0)
        self.bus.close()
        self.sim_bus.close()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    r = Rig(tmp_path_factory.mktemp("live"))
    yield r
    r.close()


def velocities(track: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_mid, speed, direction of travel in the body frame, yaw rate) by finite differences."""
    dt = np.diff(track[:, 0])
    v = np.diff(track[:, 1:3], axis=0) / dt[:, None]
    yaw_mid = 0.5 * (track[1:, 3] + track[:-1, 3])
    heading = np.arctan2(v[:, 1], v[:, 0]) - yaw_mid
    return 0.5 * (track[1:, 0] + track[:-1, 0]), np.hypot(v[:, 0], v[:, 1]), np.arctan2(np.sin(heading), np.cos(heading)), np.diff(track[:, 3]) / dt


def open_spot(rig: Rig) -> tuple[float, float, float]:
    """The free cell of the served ground-truth occupancy farthest from walls, furniture and the outside."""
    from scipy import ndimage

    from mapg_robot.sim.occupancy import PGM_FREE, read_pgm

    occ = rig.bus.query_json("mapg/sim/scene_graph")["occupancy"]
    free = read_pgm(Path(occ["pgm"]).read_bytes()) == PGM_FREE
    dist = ndimage.distance_transform_edt(free) * occ["resolution"]
    r, c = np.unravel_index(np.argmax(dist), dist.shape)
    return occ["origin"][0] + (c + 0.5) * occ["resolution"], occ["origin"][1] + (r + 0.5) * occ["resolution"], 0.3


def test_every_topic_a_mapping_node_needs_arrives_at_its_rate_with_rmw_zenoh_keys(rig):
    from mapg_robot.bus.keys import topic_key
    from mapg_robot.msgs.typestore import deserialize

    time.sleep(2.5)
    types = {"/scan_left": "sensor_msgs/msg/LaserScan", "/scan_right": "sensor_msgs/msg/LaserScan",
             "/odom": "nav_msgs/msg/Odometry", "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
             "/clock": "rosgraph_msgs/msg/Clock", "/detections": "vision_msgs/msg/Detection3DArray",
             "/mapg/sim/ground_truth": "geometry_msgs/msg/PoseStamped"}
    with rig.lock:
        got = {t: list(v) for t, v in rig.samples.items()}
    assert set(types) <= set(got)
    periods = {"/scan_left": 0.1, "/scan_right": 0.1, "/odom": 1 / 30, "/clock": 0.05, "/mapg/sim/ground_truth": 0.02}
    for topic, msgtype in types.items():
        tk, info = got[topic][-1]
        assert info.key == topic_key(DOMAIN, topic, msgtype) and len(info.attachment.to_bytes()) == 33
        msgs = [deserialize(i.cdr, msgtype) for _, i in got[topic]]
        if topic in periods:
            stamps = [m.clock if topic == "/clock" else m.header.stamp for m in msgs]
            t = np.array([s.sec + s.nanosec * 1e-9 for s in stamps])
            steps = np.diff(t) / periods[topic]
            assert len(t) >= 1.5 / periods[topic] and np.allclose(steps, np.round(steps), atol=1e-3), topic
            assert np.mean(np.round(steps) == 1) > 0.9, topic  # (almost) no sample dropped
    scan = deserialize(got["/scan_left"][-1][1].cdr, types["/scan_left"])
    assert scan.header.frame_id == "lidar_l_link" and len(scan.ranges) == 540 and np.isfinite(scan.ranges).sum() > 200
    static = deserialize(got["/tf_static"][-1][1].cdr, types["/tf_static"])
    assert {"lidar_l_link", "lidar_r_link", "zed_left_camera_optical_frame"} <= {t.child_frame_id for t in static.transforms}
    odom = deserialize(got["/odom"][-1][1].cdr, types["/odom"])
    assert (odom.header.frame_id, odom.child_frame_id) == ("odom", "base_link")
    doc = rig.bus.query_json("mapg/sim/scene_graph")
    assert doc["schema"] == "mapg-sim-gt/1" and len(doc["objects"]) >= 25 and Path(doc["occupancy"]["pgm"]).is_file()


def test_twist_moves_the_robot_as_integrated_and_the_timeout_stops_it(rig):
    rig.sim.reset(open_spot(rig))
    collisions = rig.sim.status().collisions
    t0 = rig.now()
    rig.drive((0.2, 0.1, 0.5), 2.5)
    time.sleep(1.8)
    last = rig.sim.status().last_cmd_stamp_ns * 1e-9
    gt = rig.track("gt", t0)
    t, speed, heading, wz = velocities(gt)
    cruise = (t > t0 + 0.8) & (t < last)
    assert cruise.sum() > 50
    assert speed[cruise] == pytest.approx(math.hypot(0.2, 0.1), abs=0.005)
    assert wz[cruise] == pytest.approx(0.5, abs=0.01)
    assert heading[cruise] == pytest.approx(math.atan2(0.1, 0.2), abs=0.02)  # swerve: sideways component kept
    still_going = (t > last) & (t < last + LATENCY + TIMEOUT - 0.03)
    assert still_going.sum() > 10 and np.all(speed[still_going] > 0.2)
    stopped = t > last + LATENCY + TIMEOUT + math.hypot(0.2, 0.1) / 0.5 + 0.05
    assert stopped.sum() > 10 and np.all(speed[stopped] < 1e-6) and np.all(np.abs(wz[stopped]) < 1e-6)
    decel = (t > last + LATENCY + TIMEOUT) & ~stopped
    assert np.all(np.diff(speed[decel]) / np.diff(t[decel]) > -0.5 - 0.03)  # decelerates, within 0.5 m/s^2
    assert rig.sim.status().collisions == collisions

    odom = rig.track("odom", t0 + 0.3, last + 1.5)  # odom vs truth over the same stretch, start frame
    truth = rig.track("gt", odom[0, 0], odom[-1, 0])

    def rel(a):
        c, s = math.cos(a[0, 3]), math.sin(a[0, 3])
        d = a[-1, 1:3] - a[0, 1:3]
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])

    dist = np.sum(np.hypot(*np.diff(truth[:, 1:3], axis=0).T))
    err = np.linalg.norm(rel(odom) - rel(truth))
    assert dist > 0.4 and 1e-4 < err < 0.05 * dist + 0.02  # drift present but bounded


def test_commands_are_clamped_to_the_acceleration_and_turn_rate_limits(rig):
    rig.sim.reset(open_spot(rig))
    t0 = rig.now()
    rig.drive((3.0, 0.0, 4.0), 1.5)
    rig.drive((0.0, 0.0, 0.0), 0.3)
    gt = rig.track("gt", t0)
    t, speed, _, wz = velocities(gt)
    acc = np.diff(speed) / np.diff(t)
    assert acc.max() < 0.5 + 0.03 and speed.max() > 0.5  # ramps at 0.5 m/s^2, not a jump to 3 m/s
    assert wz.max() == pytest.approx(1.7, abs=0.02)  # the turn-rate limit, reached after 1.13 s at 1.5 rad/s^2
    assert np.max(np.abs(np.diff(wz) / np.diff(t))) < 1.5 + 0.05
    assert speed[-1] > 0.1  # the zero command is obeyed with the base's deceleration, not at once
    rig.drive((0.0, 0.0, 0.0), 1.5)


def test_a_wall_stops_the_robot_and_counts_one_collision(rig):
    from scipy import ndimage

    from mapg_robot.sim.occupancy import PGM_OCCUPIED, read_pgm

    rig.sim.reset()  # 1 m inside the closed front door, facing into the flat
    before, sim_t0 = rig.sim.status().collisions, rig.sim.status().sim_time_s
    t0 = rig.now()
    rig.drive((-0.3, 0.0, 0.0), 3.5)  # reverse into the door and keep pushing
    st = rig.bus.query_json("mapg/sim/status")  # what a closed-loop test reads over the bus
    assert st["collisions"] == before + 1 and st["in_contact"] and st["speed"] == 0.0
    t_c, x_c, y_c, _, vx_c, vy_c, wz_c, v0_c = st["contacts"][-1]  # where and how the collision began
    assert sim_t0 <= t_c <= st["sim_time_s"] and (vx_c, vy_c, wz_c) == (-0.3, 0.0, 0.0) and 0.0 < v0_c <= 0.3 + 1e-6
    gt = rig.track("gt", t0)
    pushing = gt[gt[:, 0] > gt[-1, 0] - 0.8]
    assert np.ptp(pushing[:, 1]) < 1e-3 and np.ptp(pushing[:, 2]) < 1e-3  # stays put while pushed
    assert np.hypot(x_c - pushing[-1, 1], y_c - pushing[-1, 2]) < 1e-3  # the contact is where it stays
    occ = rig.bus.query_json("mapg/sim/scene_graph")["occupancy"]
    img = read_pgm(Path(occ["pgm"]).read_bytes())
    dist = ndimage.distance_transform_edt(img != PGM_OCCUPIED) * occ["resolution"]
    ox, oy = occ["origin"]
    c, r = int((gt[-1, 1] - ox) / occ["resolution"]), int((gt[-1, 2] - oy) / occ["resolution"])
    assert 0.44 - 0.03 < dist[r, c] < 0.44 + 0.08  # at the footprint radius from the nearest obstacle cell
    assert gt[0, 1] - gt[-1, 1] > 0.3  # it did drive back first
    rig.drive((0.3, 0.0, 0.0), 0.5)
    assert not rig.sim.status().in_contact  # driving away is free


# ---------------------------------------------------------------- the command line
def test_cli_bad_input():
    from mapg_robot.cli.sim_cmd import sim

    with pytest.raises(typer.BadParameter):
        sim(live=True, out=Path("x.mcap"))
    with pytest.raises(typer.BadParameter):
        sim(rate=2.0, duration=1.0)
    with pytest.raises(MapgError, match="--start-pose must be x,y,yaw"):
        sim(live=True, start_pose="1,2,x")
    with pytest.raises(MapgError, match="--rate"):
        sim(live=True, rate=0.0)


def _thread_nices(pid: int) -> set[int]:
    """The nice value of each thread of process `pid` (field 19 of /proc/PID/task/TID/stat)."""
    out = set()
    for stat in Path(f"/proc/{pid}/task").glob("*/stat"):
        out.add(int(stat.read_text().rsplit(")", 1)[1].split()[16]))
    return out


def test_cli_runs_until_sigterm_and_refuses_a_start_pose_in_a_wall(tmp_path):
    from mapg_robot.bus import Bus
    from mapg_robot.config.bus import BusConfig

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = tmp_path / "live.yaml"
    cfg.write_text(f"bus: {{domain_id: {DOMAIN}, listen: ['{endpoint}'], multicast_scouting: false}}\n"
                   f"sim: {{live: {{gt_dir: '{tmp_path}'}}}}\n")
    mapg = [sys.executable, "-m", "mapg_robot", "sim", "--live", "-c", str(cfg)]
    bad = subprocess.run(mapg + ["--start-pose", "0,0,0"], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert bad.returncode == 1 and "start pose" in bad.stderr and "Traceback" not in bad.stderr
    proc = subprocess.Popen(mapg, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                            env={**os.environ, "COLUMNS": "200"})
    try:
        with Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=DOMAIN)) as bus:
            ticks = []
            bus.subscribe("/clock", "rosgraph_msgs/msg/Clock", lambda m, i: ticks.append(m))
            deadline = time.monotonic() + 40
            while len(ticks) < 10 and time.monotonic() < deadline and proc.poll() is None:
                time.sleep(0.05)
            assert len(ticks) >= 10
            # the robot's stand-in runs ahead of the nodes on a busy machine: every thread at sim.live.nice
            assert _thread_nices(proc.pid) == {-10 if os.geteuid() == 0 else os.nice(0)}
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "collisions 0" in out and "CPU:" in out and (tmp_path / "apartment_s7_live.gt.json").is_file()
