"""The `mapg` entry point: help is instant, bad input gets one sentence and a non-zero exit."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.conftest import REPO

MAPG = [sys.executable, "-m", "mapg_robot"]


def run(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*MAPG, *args], capture_output=True, text=True, timeout=timeout, cwd=REPO,
                          env=dict(os.environ, **(env or {})))


def one_sentence_error(p: subprocess.CompletedProcess) -> str:
    assert p.returncode != 0
    assert "Traceback" not in p.stderr + p.stdout
    lines = [l for l in p.stderr.strip().splitlines() if l.strip()]
    errors = [l for l in lines if l.startswith("error:")]
    assert len(errors) == 1 and lines[-1] == errors[0], p.stderr  # progress bars may precede it
    return errors[0]


def test_help_lists_commands_without_heavy_imports():
    p = run("--help")
    assert p.returncode == 0
    for cmd in ("sim", "info", "replay", "monitor", "demo", "config", "bench"):
        assert cmd in p.stdout
    code = ("import sys, mapg_robot.cli.main; "
            "print(','.join(m for m in ('zenoh', 'open3d', 'gtsam', 'ompl', 'mcap', 'rosbags') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO).stdout.strip()
    assert out == "", f"heavy modules imported at CLI start-up: {out}"


def test_config_dump_resolves_env():
    p = run("config", "dump", "-c", "configs/ai_worker.yaml", env={"MAPG_BUS__DOMAIN_ID": "42"})
    assert p.returncode == 0, p.stderr
    assert "domain_id: 42" in p.stdout and "footprint_radius: 0.44" in p.stdout


def test_config_check_ok():
    p = run("config", "check", "-c", "configs/ai_worker.yaml")
    assert p.returncode == 0, p.stderr
    assert "config ok" in p.stdout


def test_invalid_config_names_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("bus:\n  domain_id: -3\n")
    line = one_sentence_error(run("config", "dump", "-c", str(bad)))
    assert "'bus.domain_id'" in line


@pytest.mark.parametrize("content,needle", [(b"", "empty"), (b"hello world" * 20, "not an MCAP file")])
def test_info_and_replay_reject_bad_files(tmp_path, content, needle):
    p = tmp_path / "bad.mcap"
    p.write_bytes(content)
    assert needle in one_sentence_error(run("info", str(p)))
    assert needle in one_sentence_error(run("replay", str(p), "--max", "-c", "configs/loopback.yaml"))


def test_info_on_missing_file(tmp_path):
    assert "does not exist" in one_sentence_error(run("info", str(tmp_path / "none.mcap")))


def test_info_of_truncated_log_names_offset(tmp_path, small_log):
    path, order = small_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    p = run("info", str(cut))
    line = one_sentence_error(p)
    assert "truncated or corrupt at byte" in line and "recovered" in line
    assert "/chatter" in p.stdout  # the salvaged part is still summarised


def test_replay_of_truncated_log_exits_nonzero_after_salvage(tmp_path, small_log):
    path, _ = small_log
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    env = {"MAPG_BUS__LISTEN": "[]", "MAPG_BUS__MULTICAST_SCOUTING": "false"}
    p = run("replay", str(cut), "--max", env=env)
    line = one_sentence_error(p)
    assert "truncated or corrupt at byte" in line
    assert "replayed" in p.stdout


def test_info_of_default_log():
    p = run("info", "logs/default.mcap")
    assert p.returncode == 0, p.stderr
    for topic in ("/scan_left", "/scan_right", "/odom", "/tf", "/tf_static", "/detections",
                  "/zed/zed_node/rgb/image_rect_color", "/zed/zed_node/depth/depth_registered",
                  "/zed/zed_node/rgb/camera_info"):
        assert topic in p.stdout


def test_bad_replay_rate():
    assert "--rate" in one_sentence_error(run("replay", "logs/default.mcap", "--rate", "-1"))


@pytest.mark.parametrize("args", [["--bogus"], ["info"], ["replay", "logs/default.mcap", "--rate", "abc"], ["config", "nope"]])
def test_usage_errors_exit_2_without_traceback(args):
    p = run(*args)
    assert p.returncode == 2 and "Traceback" not in p.stderr + p.stdout


def test_replay_unknown_topic_is_named():
    line = one_sentence_error(run("replay", "logs/default.mcap", "--max", "--topics", "/odom,/typo"))
    assert "/typo" in line


def test_unreadable_config(tmp_path):
    bad = tmp_path / "bin.yaml"
    bad.write_bytes(b"\xff\xfe\x00bus")
    assert "UTF-8" in one_sentence_error(run("config", "dump", "-c", str(bad)))
    assert "not a file" in one_sentence_error(run("config", "dump", "-c", str(tmp_path)))


def test_error_messages_print_user_text_verbatim(tmp_path):
    """A path with [brackets] is not rich markup and ':x:' in a file line is not an emoji."""
    d = tmp_path / "[red]logs[x]"
    d.mkdir()
    p = run("info", str(d / "a.mcap"))
    assert p.returncode == 1 and f"log {d / 'a.mcap'} does not exist" in one_sentence_error(p)
    rel = tmp_path / "bad.relations"
    rel.write_text("root:x:0:0:root:/root:/bin/bash\n")
    traj = tmp_path / "t.tum"
    traj.write_text("1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n")
    p = run("eval-traj", str(traj), "--relations", str(rel))
    assert p.returncode == 1 and "'root:x:0:0:root:/root:/bin/bash'" in one_sentence_error(p)
