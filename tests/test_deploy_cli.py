"""`mapg bench deploy` (cli/bench_deploy_cmd.py, bench/deploy_measure.py): its options and one real run.

The run (root: network namespaces) is the secure live edge end to end through the CLI: one command + STOP
round, one full drive (`--drives`), a 5 s outage with its recovery (bench/deploy_recovery.py), the edge's map
scored against the simulator's ground truth (`--quality`, bench/deploy_quality.py), the JSON report.
It takes 1-3 minutes (66 s at load 14), so it is marked slow (tests/test_secure_deploy_edge.py covers the same outage in
`make test`).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from mapg_robot.bench.netns import netns_unavailable
from tests.conftest import REPO

MAPG = [sys.executable, "-m", "mapg_robot"]


def test_help_shows_drives_with_an_example():
    p = subprocess.run([*MAPG, "bench", "deploy", "--help"], capture_output=True, text=True, cwd=REPO, timeout=120,
                       env={"COLUMNS": "200", "PATH": "/usr/bin:/bin"})
    assert p.returncode == 0, p.stderr
    assert "--drives" in p.stdout and "driven to its end" in p.stdout, p.stdout
    assert "--drives 16" in p.stdout, p.stdout  # the example
    bad = subprocess.run([*MAPG, "bench", "deploy", "--drives", "-1"], capture_output=True, text=True, cwd=REPO,
                         timeout=120)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr, bad.stderr


@pytest.mark.slow
@pytest.mark.skipif(netns_unavailable() is not None, reason=f"no network namespaces here: {netns_unavailable()}")
def test_a_secure_live_edge_run_with_a_full_drive_and_an_outage(tmp_path):
    report = tmp_path / "deploy.json"
    p = subprocess.run([*MAPG, "bench", "deploy", "--edge", "live", "--secure", "--n", "1", "--drives", "1",
                        "--outage", "5", "--meter", "0", "--quality", "--report", str(report)], capture_output=True, text=True,
                       cwd=REPO, timeout=900)
    print(p.stdout[-3000:])
    assert p.returncode == 0 and "Traceback" not in p.stdout + p.stderr, p.stderr[-2000:]
    res = json.loads(report.read_text())
    assert res["drives"]["n"] == 1 and len(res["drives"]["rows"]) == 1, res["drives"]
    assert "full drives (1):" in p.stdout
    (o,) = res["outages"]
    assert o["zero_ms"] is not None and o["zero_ms"] <= 1e3 * res["cmd_timeout_s"], o
    assert o["routers"] in ("reconnected", "kept") and o["pose_s"] is not None, o
    assert o["replayed"] == 0 and o["trajectories"] == 0, o
    q = res["mapping_quality"]  # the edge's map, saved by its mapping node, against the simulator's truth
    assert q["keyframes"] >= 3 and q["ate_rmse_m"] < 0.05, q
    assert q["objects_matched"] >= 1 and q["precision"] >= 0.8, q
    assert "edge map across the link: keyframe ATE" in p.stdout
