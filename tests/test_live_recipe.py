"""The README's live session on one machine (issue 15 item 1), run exactly as written: the three commands
between the `live-recipe` markers start in this order, the later ones join the first one's loopback
endpoint, the live map reaches the bus, the web console serves its page, and Ctrl-C ends each with exit 0."""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time

import pytest

from tests.conftest import REPO, page_up

MAPG = [sys.executable, "-m", "mapg_robot"]


def recipe() -> list[list[str]]:
    text = (REPO / "README.md").read_text()
    block = re.search(r"<!-- live-recipe -->\s*```bash\n(.*?)```\s*<!-- /live-recipe -->", text, re.S)
    assert block, "README.md has no live-recipe block"
    lines = [ln.split("#", 1)[0].strip() for ln in block.group(1).splitlines()]
    return [shlex.split(ln) for ln in lines if ln]


def _port_free(port: int) -> bool:
    import socket

    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


def test_the_readme_live_session_runs_as_written(tmp_path):
    cmds = recipe()
    assert [c[:3] for c in cmds] == [["mapg", "sim", "--live"], ["mapg", "run", "-c"], ["mapg", "console", "--web"]]
    if not (_port_free(7447) and _port_free(8080)):
        pytest.skip("ports 7447 / 8080 are in use on this machine (the recipe uses the defaults)")
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    procs: list[subprocess.Popen] = []
    logs = []
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        for i, cmd in enumerate(cmds):
            log = open(tmp_path / f"{i}.log", "w")
            logs.append(log)
            procs.append(subprocess.Popen([*MAPG, *cmd[1:]], cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT))
            if i == 0:  # the hub first: its endpoint must be taken before the others start
                deadline = time.monotonic() + 60
                while _port_free(7447):
                    assert procs[0].poll() is None and time.monotonic() < deadline, (tmp_path / "0.log").read_text()
                    time.sleep(0.1)
        cfg = load_config(REPO / "configs" / "loopback.yaml")
        got = threading.Event()
        with Bus(cfg.bus) as observer:  # a fourth process on the same endpoint: it joins too
            observer.subscribe("/map", "nav_msgs/msg/OccupancyGrid", lambda _m, _i: got.set())
            deadline = time.monotonic() + 180
            while not (got.is_set() and page_up("http://127.0.0.1:8080/")):
                for i, p in enumerate(procs):
                    assert p.poll() is None, f"{cmds[i]} ended: {(tmp_path / f'{i}.log').read_text()[-2000:]}"
                assert time.monotonic() < deadline, [(tmp_path / f"{i}.log").read_text()[-800:] for i in range(3)]
                time.sleep(0.2)
        for p in reversed(procs):  # Ctrl-C, as a person ends the session
            p.send_signal(signal.SIGINT)
            assert p.wait(60) == 0, [(tmp_path / f"{i}.log").read_text()[-1500:] for i in range(3)]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        for log in logs:
            log.close()
