"""Bad config files (issue 16 item 4): each refused in one sentence naming the key, by `load_config` and so by
`mapg config check` and every command; the same checks for the calibration file."""

from __future__ import annotations

import pytest

from mapg_robot.calibration import load_calibration
from mapg_robot.config.app import load_config
from mapg_robot.errors import CalibrationError, ConfigError
from tests.conftest import REPO
from tests.test_cli import run

BAD = [
    ("robot:\n  base:\n    linear:\n      velocity: .inf\n", "'robot.base.linear.velocity' should be less than or equal to 20"),
    ("robot:\n  base:\n    linear:\n      velocity: 1.0e300\n", "'robot.base.linear.velocity' should be less than"),
    ("sim:\n  live:\n    start_pose: [.nan, 0, 0]\n", "'sim.live.start_pose[0]' must be a finite number (got nan)"),
    ("control:\n  kp_xy: .nan\n", "'control.kp_xy'"),
    ("bus:\n  domain_id: true\n", "'bus.domain_id' should be a number, not true"),
    ("bus:\n  domain_id: 3\n  domain_id: 4\n", "the key 'domain_id' appears twice (lines 2 and 3); keep one"),
    ("bus:\n  connect: ['tcp/::::']\n", "the endpoint 'tcp/::::' has no valid port"),
    ("bus:\n  listen: ['tcp/a b:7447']\n", "has no valid host or IP address"),
    ("bus:\n  connect: ['zenoh://robot:7447']\n", "does not start with a Zenoh protocol"),
    ("robot:\n  base:\n    cmd_vel_topic: '/cmd vel//'\n", "'robot.base.cmd_vel_topic' is not a ROS 2 topic name"),
    ("mapping:\n  odom:\n    scan2d:\n      topics: ['/scan', 'bad topic']\n",
     "'mapping.odom.scan2d.topics[1]' is not a ROS 2 topic name"),
    ("robot:\n  lidars_2d: []\nmapping_node:\n  auto_sensors: false\n", "the scan2d front end needs a LaserScan topic"),
    ("a: " + "[" * 5000 + "]" * 5000 + "\n", "it nests deeper than 64 levels"),
]


@pytest.mark.parametrize("text, sentence", BAD, ids=[b[1][:40] for b in BAD])
def test_a_bad_config_is_one_sentence_naming_the_problem(tmp_path, text: str, sentence: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(p, environ={})
    assert sentence in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_config_check_refuses_with_the_same_sentence_and_exit_1(tmp_path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(BAD[4][0])
    r = run("config", "check", "-c", str(p))
    assert r.returncode == 1 and BAD[4][1] in r.stderr + r.stdout and "Traceback" not in r.stderr, r.stderr


def test_environment_overrides_get_the_same_checks() -> None:
    with pytest.raises(ConfigError, match="'bus.domain_id' should be a number, not true"):
        load_config(None, environ={"MAPG_BUS__DOMAIN_ID": "true"})
    with pytest.raises(ConfigError, match="must be a finite number"):
        load_config(None, environ={"MAPG_SIM__LIVE__START_POSE": "[0, .inf, 0]"})


def test_good_configs_still_load(tmp_path) -> None:
    p = tmp_path / "ok.yaml"
    p.write_text("base: &b {domain_id: 7}\nbus:\n  <<: *b\n  listen: ['tcp/[::1]:7447', 'unixsock-stream//tmp/s']\n"
                 "robot:\n  base:\n    linear:\n      velocity: 0.5\n")
    with pytest.raises(ConfigError, match="'base' is not a known setting"):  # the anchor's own key is refused
        load_config(p, environ={})
    p.write_text("bus:\n  domain_id: 7\n  listen: ['tcp/[::1]:7447', 'unixsock-stream//tmp/s']\n"
                 "robot:\n  base:\n    linear:\n      velocity: 0.5\n")
    cfg = load_config(p, environ={})
    assert cfg.bus.domain_id == 7 and cfg.robot.base.linear.velocity == 0.5
    assert cfg.robot.base.linear.acceleration == 0.5  # a partial override keeps the other limits
    for path in sorted((REPO / "configs").glob("*.yaml")):
        load_config(path, environ={})


def test_a_nan_or_duplicated_calibration_is_refused(tmp_path) -> None:
    text = (REPO / "calibration" / "ai_worker.yaml").read_text()
    assert "xyz: [-0.111881" in text
    (tmp_path / "ai_worker.yaml").write_text(text.replace("xyz: [-0.111881", "xyz: [.nan", 1))
    with pytest.raises(CalibrationError, match=r"must be a finite number \(got nan\)"):
        load_calibration("ai_worker", tmp_path)
    (tmp_path / "ai_worker.yaml").write_text(text.replace("xyz: [-0.111881", "xyz: [1, 2, 3]\n    xyz: [-0.111881", 1))
    with pytest.raises(CalibrationError, match="the key 'xyz' appears twice"):
        load_calibration("ai_worker", tmp_path)
    assert load_calibration("ai_worker").robot_id == "ai_worker"
