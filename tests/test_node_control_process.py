"""Issue 14 item 4: the control node in its own child process, supervised by the runtime (`mapg run`).

Real processes and a real Zenoh loopback bus: the runtime (grounding + planner here, control as
nodes/control_process.ControlProcess) drives a probe base that follows the Twist it gets; the
status shows the child; stop gives zero; closing the runtime stops the child first and it exits 0;
a child killed from outside is reported like a dead node; a parent SIGKILLed or Ctrl-C'd leaves
no orphan behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import REPO, free_port, wait_until
from tests.test_node_runtime import GT, START


def _gone(pid: int) -> bool:
    """The process has exited (a zombie waiting for a reaper counts as exited)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


class Rig:
    def __init__(self, domain_id: int):
        from drivers.cmd_vel import subscribe_cmd_vel
        from mapg_robot.bench.motion_live import Inbox
        from mapg_robot.bench.stop import TwistPoseFeed
        from mapg_robot.bus.keys import EVENT_QOS
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.nodes.runtime import Runtime

        cfg = load_config(None, environ={})
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        cfg.bus = BusConfig(listen=[self.endpoint], multicast_scouting=False, domain_id=domain_id, node_name="mapg")
        cfg.collision_monitor.enabled = False  # no scans on this bus
        self.cfg = cfg
        self.runtime = Runtime(cfg, ("grounding", "planner", "control"), map_path=GT, control_placement="process")
        self.probe = Bus(BusConfig(connect=[self.endpoint], multicast_scouting=False, domain_id=domain_id,
                                   node_name="probe"))
        self.state, self.cmd_vel = Inbox(), Inbox()
        self.probe.subscribe(cfg.control_node.state_topic, "std_msgs/msg/String", self.state)
        self.base = TwistPoseFeed(self.probe, cfg, START)

        def on_cmd(cmd, info, msgtype):
            self.base.on_cmd(cmd, info, msgtype)
            self.cmd_vel(cmd, info)

        self._subs = subscribe_cmd_vel(self.probe, cfg.robot.base.cmd_vel_topic, on_cmd)
        self.command_pub = self.probe.publisher(cfg.grounding_node.command_topic, "std_msgs/msg/String", EVENT_QOS)
        gn = cfg.grounding_node
        self.stop_pub = self.probe.publisher(gn.stop_topic, gn.stop_msgtype, EVENT_QOS)

    @property
    def child(self):
        return self.runtime.nodes["control"]

    def start(self) -> None:
        self.runtime.start()
        self.base.start()
        assert self.child.wait_ready(60.0), self.child.failure
        assert self.command_pub.wait_for_subscribers(10.0)
        # the child subscribes to the trajectories and the pose (the planner's publisher sees it)
        assert self.runtime.nodes["planner"].traj_pub.wait_for_subscribers(20.0, settle_s=0.3)

    def drive(self):
        from mapg_robot.msgs.nav import string_msg

        t0 = time.perf_counter()
        self.command_pub.publish(string_msg("go two meters in front of the sofa"))
        got = self.state.wait_for(lambda t, m: t > t0 and json.loads(m.data)["status"] == "following", 20.0)
        assert got is not None, "the control process never followed a trajectory"
        assert self.cmd_vel.wait_for(lambda t, m: t > t0 and abs(m.vx) + abs(m.vy) > 1e-3, 5.0) is not None

    def close(self) -> None:
        self.base.close()
        self.runtime.close()
        self.probe.close()


@pytest.fixture
def rig():
    switch = sys.getswitchinterval()
    r = Rig(51)
    try:
        r.start()
        yield r
    finally:
        r.close()
        sys.setswitchinterval(switch)


def test_the_control_process_drives_stops_and_is_closed_first_with_zero(rig):
    from mapg_robot.msgs.typestore import msg_class

    child = rig.child
    pid = child.pid
    assert pid is not None and pid != os.getpid() and child.priority  # e.g. "SCHED_FIFO 20" or "normal priority"
    rig.drive()
    summary = rig.runtime.summary()["control"]
    assert summary["values"]["pid"] == pid and summary["values"]["status"] == "following", summary
    t_stop = time.perf_counter()
    rig.stop_pub.publish(msg_class(rig.cfg.grounding_node.stop_msgtype)())
    zero = rig.cmd_vel.wait_for(lambda t, m: t > t_stop and m.vx == m.vy == m.wz == 0.0, 2.0)
    assert zero is not None
    print(f"\nstop -> zero Twist from the control process after {1e3 * (zero[0] - t_stop):.1f} ms ({child.priority})")
    rig.drive()  # moving again, then the runtime closes: the child first, zero before it exits
    t_close = time.perf_counter()
    rig.runtime.close()
    assert child.returncode == 0 and _gone(pid)
    assert rig.cmd_vel.wait_for(lambda t, m: t > t_close and m.vx == m.vy == m.wz == 0.0, 2.0) is not None
    assert rig.runtime.failures == []


def test_a_killed_control_process_is_reported_like_a_dead_node(rig):
    child = rig.child
    os.kill(child.pid, signal.SIGKILL)
    assert wait_until(lambda: child.failure is not None, 10.0)
    assert "killed by signal 9" in child.failure and rig.runtime.failures == [child.failure]
    st = rig.runtime.summary()["control"]
    assert st["level"] == 2 and "control process" in st["message"]
    assert not rig.runtime.wait(0.0)  # the other nodes keep running


PARENT = """
import sys
from mapg_robot.config.app import load_config
from mapg_robot.config.bus import BusConfig
from mapg_robot.nodes.runtime import Runtime
cfg = load_config(None, environ={{}})
cfg.bus = BusConfig(listen=[{endpoint!r}], multicast_scouting=False, domain_id=52)
rt = Runtime(cfg, ("control",), control_placement="process")
rt.start()
assert rt.nodes["control"].wait_ready(60.0), rt.nodes["control"].failure
print(rt.nodes["control"].pid, flush=True)
rt.wait()
"""


def test_a_parent_killed_with_sigkill_leaves_no_orphan():
    proc = subprocess.Popen([sys.executable, "-c", PARENT.format(endpoint=f"tcp/127.0.0.1:{free_port()}")],
                            cwd=REPO, stdout=subprocess.PIPE, text=True)
    try:
        child = int(proc.stdout.readline())
        assert not _gone(child)
        proc.send_signal(signal.SIGKILL)
        proc.wait(5)
        assert wait_until(lambda: _gone(child), 10.0), "the control process outlived its parent"
    finally:
        proc.kill()
        proc.wait(5)


def test_mapg_run_ctrl_c_stops_the_control_process_and_exits_0(tmp_path):
    """`mapg run` in its own process group; Ctrl-C reaches the group (parent and child) as in a terminal."""
    from mapg_robot.bus.presence import PresenceWatch
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.bus import BusConfig

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "MAPG_BUS__LISTEN": json.dumps([endpoint]), "MAPG_BUS__DOMAIN_ID": "53",
           "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_COLLISION_MONITOR__ENABLED": "false"}
    report = tmp_path / "report.json"
    proc = subprocess.Popen([sys.executable, "-m", "mapg_robot", "run", "--map", str(GT), "--report", str(report)],
                            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    probe = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=53, node_name="probe"))
    try:
        watch = PresenceWatch(probe)
        assert wait_until(lambda: {"control", "planner"} <= watch.alive() or proc.poll() is not None, 90.0), \
            proc.stderr.read() if proc.poll() is not None else "mapg run never came up"
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err[-2000:]
        final = json.loads(report.read_text())
        pid = final["control"]["values"]["pid"]
        assert pid and _gone(pid) and "control" in out
        assert wait_until(lambda: "control" in watch.lost(), 5.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
        probe.close()
