"""`mapg` lets OpenMP threads sleep between parallel regions unless the caller chose otherwise (cli/main.py)."""

from __future__ import annotations

import os
import subprocess
import sys

from tests.conftest import REPO

PROBE = "import os, mapg_robot.cli.main; print(os.environ['OMP_WAIT_POLICY'])"


def _policy(env: dict[str, str]) -> str:
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip()


def test_passive_by_default_and_the_callers_choice_wins():
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _policy(env) == "PASSIVE"
    assert _policy({**env, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"
