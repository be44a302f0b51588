"""The consoles' status line (console/narrate.py) and map-session reset (console/mapsession.py): pure."""

from __future__ import annotations

import numpy as np

from mapg_robot.console.views import GridView, Latest, NodeHealth
from mapg_robot.console.mapsession import clear_session, frame_change
from mapg_robot.console.narrate import Narrator


def _texts(notices):
    return [n["text"] for n in notices]


def test_cancel_arrival_deadline_refusal_and_collision_are_one_sentence_each():
    n = Narrator()
    assert n.update("control_state", {"status": "idle"}) == []
    assert n.update("control_state", {"status": "following"}) == []
    got = n.update("control_state", {"status": "cancelled", "reason": "operator cancelled", "missed_deadlines": 2,
                                     "max_gap_ms": 180.0})
    assert _texts(got) == ["Motion cancelled: operator cancelled.",
                           "The control loop missed its deadline (2 late ticks so far, longest gap 180.0 ms)."]
    assert got[0]["status"] == "stopped"
    assert n.update("control_state", {"status": "cancelled", "reason": "another cancel", "missed_deadlines": 2}) == []
    n.update("control_state", {"status": "following", "missed_deadlines": 2})
    assert _texts(n.update("control_state", {"status": "arrived", "missed_deadlines": 2})) == ["Arrived at the goal."]
    tele = {"message": "teleop refused: a trajectory is running", "message_ns": 5, "active": False}
    got = n.update("control_state", {"status": "arrived", "missed_deadlines": 2, "teleop": tele})
    assert got[0]["level"] == "warn" and got[0]["text"].startswith("Teleop refused: a trajectory is running")
    col = {"action": "stop", "source": "lidar", "reason": "obstacle 0.06 m inside the stop zone"}
    got = n.update("control_state", {"status": "arrived", "missed_deadlines": 2, "teleop": tele, "collision": col})
    assert _texts(got) == ["Collision monitor stops the base: obstacle 0.06 m inside the stop zone."]


def test_node_lag_and_silence_turn_into_sentences_and_back():
    n = Narrator(silent_after_s=5.0)
    t0 = 10**18
    assert n.update("status", ("mapping", NodeHealth(0, "mapping", {}, t0))) == []
    got = n.update("status", ("mapping", NodeHealth(1, "mapping is 3.1 s of sensor time behind the newest input "
                                                      "(over 2 s)", {}, t0)))
    assert got[0]["level"] == "warn" and got[0]["text"].startswith("mapping: mapping is 3.1 s of sensor time behind")
    assert n.update("status", ("mapping", NodeHealth(1, "still behind", {}, t0))) == []  # same level: said once
    assert _texts(n.silent(t0 + 6 * 10**9)) == ["mapping: no status for 6 s (stuck, or gone)."]
    assert n.silent(t0 + 7 * 10**9) == []
    assert n.update("status", ("mapping", NodeHealth(0, "mapping", {}, t0 + 8 * 10**9)))[0]["level"] == "info"


def test_a_missing_anchor_is_an_answer_and_plans_that_fail_are_said():
    n = Narrator()
    got = n.update("grounding_result", {"status": "clarification", "clarification_kind": "absent_anchor",
                                        "clarification": "There is no piano in the map."})
    assert got == [{"level": "warn", "text": "There is no piano in the map.", "status": "not-found"}]
    assert _texts(n.update("plan_result", {"status": "failed", "message": "no path found within 0.50 s"})) == [
        "Plan failed: no path found within 0.50 s."]
    assert n.update("plan_result", {"status": "planned"}) == []


def test_a_refused_answer_keeps_an_open_question_open():
    """The page shows a refused answer itself; the notice must agree: an option the question did not offer
    leaves it open (status clarification, as the page sets it), a repeated or superseded answer is an error.
    A notice saying 'error' after the page's reply turned an open question into an error (a CI flake)."""
    n = Narrator()
    wrong = {"status": "error", "kind": "bad_answer", "message": "the question did not offer option 'sofa_1'",
             "answer_to": {"clarification_id": "q1", "reason": "not_offered"}}
    assert n.update("grounding_result", wrong)[0]["status"] == "clarification"
    again = {**wrong, "answer_to": {"clarification_id": "q1", "reason": "already_answered"}}
    assert n.update("grounding_result", again)[0]["status"] == "error"


def test_a_map_in_another_frame_or_a_new_run_clears_the_session():
    g = np.zeros((2, 2), np.int8)
    a, b = GridView(g, 0.05, (0, 0), 1, "map"), GridView(g, 0.05, (0, 0), 2, "odom")
    assert frame_change(None, a) is None and frame_change(a, a) is None
    assert frame_change(a, b) == "the map is now in frame 'odom' (was 'map')"
    L = Latest(map=a, path_xyyaw=np.zeros((2, 3)), control_state={"status": "idle"})
    clear_session(L)
    assert L.map is None and L.path_xyyaw is None and L.control_state == {"status": "idle"}
    assert Narrator().update("reset", "the mapping node restarted")[0]["text"].startswith("Map view reset")


def test_the_map_publisher_coming_back_as_a_new_process_resets_the_console(loopback_endpoint):
    """Real Zenoh presence tokens: a mapping node seen, gone, and a new one (a new `mapg run`)."""
    import threading
    import time

    from mapg_robot.bus.presence import declare_presence
    from mapg_robot.bus.session import Bus
    from mapg_robot.console.mapsession import SessionWatch
    from tests.conftest import loopback_bus_config

    hub = Bus(loopback_bus_config(loopback_endpoint, "hub", True, domain_id=34))
    resets: list[str] = []
    got = threading.Event()
    watch = SessionWatch(hub, lambda why: (resets.append(why), got.set()))

    def node_session(name: str):
        b = Bus(loopback_bus_config(loopback_endpoint, name, False, domain_id=34))
        return b, declare_presence(b, "mapping")

    try:
        first, token = node_session("run1")
        deadline = time.monotonic() + 10
        while "mapping" not in watch._alive or not watch._alive["mapping"]:
            assert time.monotonic() < deadline, "the first mapping node was not seen"
            time.sleep(0.02)
        assert resets == []  # the first sighting is no new run
        token.close()
        first.close()
        while watch._alive["mapping"]:
            assert time.monotonic() < deadline, "the first mapping node did not go"
            time.sleep(0.02)
        second, _ = node_session("run2")
        assert got.wait(10.0)
        assert resets == ["the mapping node restarted (a new run): the old map, path and goals are cleared"]
        second.close()
    finally:
        watch.close()
        hub.close()
