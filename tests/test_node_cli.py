"""`mapg run` / `mapg node ...` as processes: a command drives the base, SIGTERM -> zero Twist, exit 0."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

from tests.conftest import REPO

GT = REPO / "logs" / "default.gt.json"


def _env(endpoint: str, listen: bool) -> dict[str, str]:
    return {**os.environ, "MAPG_BUS__DOMAIN_ID": "30", "MAPG_BUS__MULTICAST_SCOUTING": "false",
            "MAPG_BUS__LISTEN": json.dumps([endpoint] if listen else []),
            "MAPG_BUS__CONNECT": json.dumps([] if listen else [endpoint]),
            # the probe's pose feed shares a loaded machine; this test is about the process. (`mapg run`
            # runs the control node in its own process: a late tick is counted and re-timed, no headroom)
            "MAPG_CONTROL__STALE_AFTER_S": "1.0"}


def test_run_drives_the_base_and_sigterm_sends_zero_then_exits_0(loopback_endpoint):
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.msgs.geometry import se2_matrix
    from mapg_robot.msgs.nav import pose_stamped_msg

    proc = subprocess.Popen([sys.executable, "-m", "mapg_robot", "run", "--map", str(GT)],  # no mapping node
                            cwd=REPO, env=_env(loopback_endpoint, True),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe"))
    twists, done = Inbox(), threading.Event()
    try:
        probe.subscribe("/cmd_vel", "geometry_msgs/msg/Twist", twists)
        pose_pub = probe.publisher("/mapg/pose", "geometry_msgs/msg/PoseStamped")

        def poses():
            while not done.is_set():
                pose_pub.publish(pose_stamped_msg(se2_matrix(1.0, 4.705, 0.0), time.time_ns(), "map"))
                done.wait(0.02)

        threading.Thread(target=poses, daemon=True).start()
        # the control node is a child process of `mapg run`, a peer of its own: wait until this
        # (connect-only) probe has a link to it, as to the others (their presence tokens reach it)
        from mapg_robot.bus.presence import PresenceWatch

        watch, end = PresenceWatch(probe), time.monotonic() + 120.0
        while not {"grounding", "planner", "control"} <= watch.alive() and proc.poll() is None \
                and time.monotonic() < end:
            time.sleep(0.05)
        assert {"grounding", "planner", "control"} <= watch.alive(), proc.stderr.read() if proc.poll() else "no nodes"
        reply = json.loads(probe.query("mapg/command", "go to the fridge", timeout_s=60))
        assert reply["status"] == "grounded" and reply["will_move"], reply
        moving = twists.wait_for(lambda t, m: abs(m.linear.x) + abs(m.linear.y) + abs(m.angular.z) > 1e-3, 10.0)
        assert moving is not None, "the base was never driven"
        t_term = time.perf_counter()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err[-2000:]
        after = [m for t, m in twists.items() if t > t_term]
        assert after and after[-1].linear.x == after[-1].linear.y == after[-1].angular.z == 0.0
        assert "control" in out and "grounding" in out and "mapping" not in out  # the final status lines
    finally:
        done.set()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        probe.close()


def test_node_commands_reject_bad_input_with_one_sentence(tmp_path):
    env = {**os.environ, "MAPG_BUS__MULTICAST_SCOUTING": "false"}
    run = lambda *a: subprocess.run([sys.executable, "-m", "mapg_robot", *a], cwd=REPO, env=env,  # noqa: E731
                                    capture_output=True, text=True, timeout=60)
    bad = run("run", "--nodes", "grounding,teleop", "--duration", "1")
    assert bad.returncode == 1 and "unknown node(s) teleop" in bad.stderr and "Traceback" not in bad.stderr
    missing = run("node", "grounding", "--map", str(tmp_path / "nowhere"), "--duration", "1")
    assert missing.returncode == 1 and "does not exist" in missing.stderr and "Traceback" not in missing.stderr
