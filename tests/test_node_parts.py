"""Pure parts of the runtime nodes: stop recognition, command payloads, questions, goal messages, records."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.nodes.commands import CANCEL, STOP, CommandIds, is_question, parse_command, stop_kind


@pytest.mark.parametrize("text", ["stop", "STOP!", "halt", "please stop now", "stop the robot", "Stop moving.",
                                  "emergency stop", "e-stop", "stop right there", "robot, stop immediately",
                                  "freeze!", "stop it", "stop at once"])
def test_whole_utterance_stops(text):
    assert stop_kind(text) == STOP


@pytest.mark.parametrize("text", ["cancel", "cancel that", "abort the mission", "never mind", "cancel the goal"])
def test_cancel_words(text):
    assert stop_kind(text) == CANCEL


@pytest.mark.parametrize("text", ["go to the bus stop", "stop next to the fridge", "halt at the door",
                                  "stop 2 m in front of the sofa", "go to the fridge", "", "stop, go to the bed",
                                  "don't stop"])
def test_a_stop_word_with_a_place_is_a_navigation_command(text):
    assert stop_kind(text) is None


def test_command_payloads_text_and_json():
    ids = CommandIds(start_ns=0x10 * 10**9)
    c = parse_command(b"  go to the fridge \n", ids, "topic", 5)
    assert (c.text, c.id, c.recv_ns, c.source) == ("go to the fridge", "10-1", 5, "topic")
    j = parse_command(json.dumps({"text": "go to the bed", "id": "console-7"}), ids, "query")
    assert (j.text, j.id) == ("go to the bed", "console-7")
    assert parse_command('{"text": "x", "id": 3}', ids, "topic").id == "3"
    assert parse_command("go", ids, "topic").id == "10-2"  # ids count up; given ids do not use one


@pytest.mark.parametrize("payload, match", [(None, "empty"), (b"   ", "empty"), (b"\xff\xfe", "UTF-8"),
                                            ("{not json", "JSON"), ('{"id": 1}', "text"),
                                            ('{"text": "go", "id": [1]}', "id"), ("x" * 1001, "1000")])
def test_bad_payloads_are_one_sentence(payload, match):
    with pytest.raises(MapgError, match=match):
        parse_command(payload, CommandIds(), "topic")


@pytest.mark.parametrize("text, qtype, verb, expected", [
    ("where is 1 m to the right of the trash can?", "object_to_world", None, True),
    ("what object is in front of the bed?", "object_to_object", None, True),
    ("can you go to the fridge?", "object_to_world", "go", False),
    ("go two meters in front of the sofa", "object_to_world", "go", False),
    ("2 m left of the sofa", "object_to_world", None, False),
])
def test_questions_are_answered_not_driven_to(text, qtype, verb, expected):
    assert is_question(text, qtype, verb) is expected


# ------------------------------------------------------------------------------ goal messages
@dataclass
class _Result:  # the part of a GroundingResult the goal messages read
    nav_pose: tuple | None
    waypoints: list = field(default_factory=list)
    status: str = "grounded"


def test_candidates_nav_pose_first_then_distinct_waypoints():
    from mapg_robot.nodes.goal_msgs import goal_candidates

    res = _Result((1.0, 2.0, 0.5), [(1.02, 2.01, 0.4, 1.0), (1.5, 2.0, 0.4, 0.8), (1.51, 2.02, 0.4, 0.7),
                                    (3.0, 1.0, 0.0, 0.5), (4.0, 1.0, 0.0, 0.4)])
    c = goal_candidates(res, max_goals=3)
    assert [(g.x, g.y) for g in c] == [(1.0, 2.0), (1.5, 2.0), (3.0, 1.0)]  # near-duplicates dropped, capped at 3
    assert c[0].label == "nav_pose" and all(g.yaw == 0.5 for g in c)  # waypoints face as the nav pose


def test_candidates_without_a_nav_pose_face_away_from_the_robot():
    from mapg_robot.motion.planner import PlanningError
    from mapg_robot.nodes.goal_msgs import goal_candidates

    c = goal_candidates(_Result(None, [(2.0, 2.0, 0.4, 1.0)]), 5, robot_pose=(1.0, 1.0, 0.0))
    assert len(c) == 1 and c[0].yaw == pytest.approx(math.pi / 4)
    with pytest.raises(PlanningError, match="no goal"):
        goal_candidates(_Result(None, []), 5)


def test_candidates_path_round_trip_and_bad_frames():
    from mapg_robot.motion.planner import GoalCandidate
    from mapg_robot.msgs.typestore import deserialize, serialize
    from mapg_robot.nodes.goal_msgs import candidates_from_path, candidates_path_msg

    goals = [GoalCandidate(1.0, 2.0, 0.5, "nav_pose"), GoalCandidate(-3.0, 0.25, -2.0, "waypoint 0")]
    msg = deserialize(serialize(candidates_path_msg(goals, 123_456_789, "map"), "nav_msgs/msg/Path"),
                      "nav_msgs/msg/Path")
    back, stamp = candidates_from_path(msg, "map")
    assert stamp == 123_456_789 and [b.label for b in back] == ["candidate 0", "candidate 1"]
    assert np.allclose([(b.x, b.y, b.yaw) for b in back], [(g.x, g.y, g.yaw) for g in goals])
    with pytest.raises(MapgError, match="frame 'map'"):
        candidates_from_path(msg, "odom")
    with pytest.raises(MapgError, match="yaw"):
        candidates_path_msg([GoalCandidate(0.0, 0.0, None)], 1)


def test_density_scaled_to_percent_of_the_peak():
    from mapg_robot.msgs.nav import occupancy_grid_to_numpy
    from mapg_robot.nodes.goal_msgs import density_grid_msg, density_percent

    with np.errstate(divide="ignore"):
        logp = np.log(np.array([[0.5, 0.25, 0.0], [0.125, 0.1, 0.02]]))  # row 0 = lowest y
    pct = density_percent(logp)
    assert pct.tolist() == [[100, 50, 0], [25, 20, 4]]
    assert density_percent(np.full((2, 2), -np.inf)).max() == 0  # an empty density shows nothing

    @dataclass
    class _D:
        log_density: np.ndarray
        origin: tuple = (1.5, -2.0)
        resolution: float = 0.1

    grid, res, origin = occupancy_grid_to_numpy(density_grid_msg(_D(logp), 7, "map"))
    assert grid.tolist() == pct.tolist() and res == pytest.approx(0.1) and origin == (1.5, -2.0)


def test_records_carry_ids_stamps_and_one_sentence():
    from mapg_robot.nodes.commands import Command
    from mapg_robot.nodes.results import grounding_result_doc, plan_result_doc

    cmd = Command("go to the moon", "c-1", 42, "query")
    doc = grounding_result_doc(cmd, "error", "There is no moon in the map.", kind="bad_command")
    assert doc["schema"] == "mapg-grounding-result/1" and doc["command_id"] == "c-1" and doc["stamp_ns"] == 42
    assert doc["status"] == "error" and doc["error"] == doc["message"] and doc["query"] == "go to the moon"
    assert doc["will_move"] is False and doc["candidates"] == [] and doc["nav_pose"] is None
    json.dumps(doc)
    p = plan_result_doc("failed", "no goal is reachable", command_id="c-1", goal_stamp_ns=42,
                        tried=[((1.0, 2.0, 0.0), "nav_pose: inside an obstacle")])
    assert p["tried"] == [{"goal": [1.0, 2.0, 0.0], "reason": "nav_pose: inside an obstacle"}]
    assert p["schema"] == "mapg-plan-result/1" and p["goal_stamp_ns"] == 42 and p["trajectory_stamp_ns"] is None


def test_pose_clock_header_when_it_agrees_else_receipt():
    from mapg_robot.nodes.inputs import pose_time_s

    now = 1_800_000_000 * 10**9
    assert pose_time_s(now - 50_000_000, now, "auto", 1.0) == (pytest.approx(now * 1e-9 - 0.05), "header")
    assert pose_time_s(1_700_000_000 * 10**9, now, "auto", 1.0) == (pytest.approx(now * 1e-9), "receipt")  # a log
    assert pose_time_s(1_700_000_000 * 10**9, now, "header", 1.0)[1] == "header"
    assert pose_time_s(now, now, "receipt", 1.0)[1] == "receipt"


def test_node_selection():
    from mapg_robot.nodes.runtime import NODE_NAMES, parse_nodes

    assert parse_nodes(None) == NODE_NAMES
    assert parse_nodes("control, grounding") == ("grounding", "control")  # start order
    with pytest.raises(MapgError, match="unknown node"):
        parse_nodes("mapping,teleop")
