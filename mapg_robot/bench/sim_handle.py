"""The simulated robot of a closed-loop run: `mapg sim --live` in a subprocess, or `LiveSim` in a thread.

Both give the same view: `start_pose` (x, y, yaw in the world/GT map frame), `status()` (the
`LiveStatus` JSON: pose, velocity, collisions, ...), `scene_graph()` (the GT sidecar document),
`gt_json` (its path, a fixed map for `mapg_robot.nodes.runtime.Runtime(map_path=...)`) and
`close()`, `edit(op)` (world edits, sim/live_edit.py) and `reset(pose)` between runs. The
subprocess keeps the simulator's CPU and GIL out of the caller's process (on a loaded box an
in-process simulator starves with the nodes beside it); the thread is cheaper to start.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from mapg_robot.errors import MapgError

START_TIMEOUT_S = 90.0


def _gt_json(sim_cfg) -> Path:
    from mapg_robot.sim.gt import gt_paths

    return gt_paths(Path(sim_cfg.live.gt_dir).resolve() / f"apartment_s{sim_cfg.seed}_live.mcap")[0]


class MapgProcess:
    """`python -m mapg_robot <args>` with the bus of `bus_cfg` (peer, no multicast) and extra MAPG_* `env`;
    output kept in a temporary file; `close()` = SIGTERM, then kill after `term_timeout_s`."""

    def __init__(self, args: list[str], bus_cfg, env: dict[str, str] | None = None, term_timeout_s: float = 15.0,
                 module: str = "mapg_robot"):
        mode = "client" if bus_cfg.mode == "client" else "peer"
        full_env = dict(os.environ, MAPG_BUS__MODE=mode, MAPG_BUS__LISTEN=json.dumps(list(bus_cfg.listen)),
                        MAPG_BUS__CONNECT=json.dumps(list(bus_cfg.connect)), MAPG_BUS__MULTICAST_SCOUTING="false",
                        MAPG_BUS__DOMAIN_ID=str(bus_cfg.domain_id), MAPG_BUS__NAMESPACE=bus_cfg.namespace)
        full_env.update(env or {})
        self.args, self.term_timeout_s = args, term_timeout_s
        self._log = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([sys.executable, "-m", module, *args], env=full_env, stdout=self._log,
                                     stderr=subprocess.STDOUT, text=True)

    def check_alive(self) -> None:
        if self.proc.poll() is not None:
            raise MapgError(f"mapg {' '.join(self.args[:2])} exited with code {self.proc.returncode}: "
                            f"{self.output()[-400:]}")

    def output(self) -> str:
        if self._log.closed:
            return ""
        self._log.seek(0)
        return self._log.read()

    def close(self) -> int | None:
        """Stop the process (SIGTERM); its exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(self.term_timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        if not self._log.closed:
            self._log.close()
        return self.proc.returncode


class SimProcess:
    """`mapg sim --live` listening on `bus_cfg.listen`; the caller's bus (see `connect`) talks to it."""

    def __init__(self, bus_cfg, sim_cfg, start_pose: tuple[float, float, float] | None = None):
        self.sim_cfg, self.live, self.gt_json = sim_cfg, sim_cfg.live, _gt_json(sim_cfg)
        args = ["sim", "--live", "--seed", str(sim_cfg.seed), "--rate", str(self.live.rate)]
        if start_pose is not None:
            args += ["--start-pose", ",".join(f"{float(v):.6f}" for v in start_pose)]
        self.process = MapgProcess(args, bus_cfg, {"MAPG_SIM__LIVE__GT_DIR": str(Path(self.live.gt_dir).resolve()),
                                                   "MAPG_SIM__LIVE__CMD_LATENCY_S": str(self.live.cmd_latency_s),
                                                   "MAPG_SIM__LIVE__RGBD": json.dumps(self.live.rgbd),
                                                   "MAPG_SIM__NOISE": json.dumps(sim_cfg.noise.model_dump()),
                                                   "MAPG_SIM__HEAD": json.dumps(sim_cfg.head.model_dump())})
        self.bus = None
        self.start_pose: tuple[float, float, float] | None = None

    def connect(self, bus) -> None:
        """Wait until the simulator answers its status query on `bus`; its pose then is the start pose."""
        self.bus = bus
        end = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < end:
            self.process.check_alive()
            try:
                st = self.status(timeout_s=1.0)
            except MapgError:
                continue
            self.start_pose = tuple(float(v) for v in st["pose"])
            return
        raise MapgError(f"mapg sim --live did not answer {self.live.status_key} within {START_TIMEOUT_S:g} s")

    def status(self, timeout_s: float = 2.0) -> dict[str, Any]:
        return self.bus.query_json(self.live.status_key, timeout_s=timeout_s)

    def scene_graph(self) -> dict[str, Any]:
        return self.bus.query_json(self.live.scene_graph_key, timeout_s=5.0)

    def edit(self, op: dict[str, Any], timeout_s: float = 5.0) -> dict[str, Any]:
        """A world edit (sim/live_edit.py) over the bus; its reply."""
        from mapg_robot.sim.live_edit import edit_key

        return self.bus.query_json(edit_key(self.live), op, timeout_s=timeout_s)

    def reset(self, pose=None) -> None:
        """The robot at rest at `pose` (default: the start pose), as `LiveSim.reset`."""
        self.edit({"op": "reset", "pose": None if pose is None else [float(v) for v in pose]})

    def close(self) -> None:
        self.process.close()


class InProcessSim:
    """`LiveSim` on its own Bus (listening on `bus_cfg.listen`), run on a daemon thread."""

    def __init__(self, bus_cfg, sim_cfg, robot, start_pose: tuple[float, float, float] | None = None):
        from mapg_robot.bus import Bus
        from mapg_robot.sim.live import LiveSim

        self.bus = Bus(bus_cfg)
        try:
            self.sim = LiveSim(sim_cfg, robot, self.bus, start_pose)
        except BaseException:
            self.bus.close()
            raise
        self.start_pose, self.gt_json = self.sim.start_pose, self.sim.gt_paths[0]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self.sim.run, kwargs={"should_stop": self._stop.is_set},
                                        name="live-sim", daemon=True)

    def connect(self, _bus) -> None:
        self._thread.start()

    def status(self, timeout_s: float = 0.0) -> dict[str, Any]:
        return self.sim.status().to_json()

    def scene_graph(self) -> dict[str, Any]:
        return self.sim.scene_graph()

    def edit(self, op: dict[str, Any], timeout_s: float = 5.0) -> dict[str, Any]:
        return self.sim.edits.request(op, timeout_s)

    def reset(self, pose=None) -> None:
        self.sim.reset(pose)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(10.0)
        if not self.bus.closed:
            self.bus.close()
