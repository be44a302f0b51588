"""Nav2 mode end to end over a real loopback Zenoh bus: grounding -> Nav2 bridge -> a fake Nav2.

The grounding node grounds a typed command on the simulator's GT map; the bridge hands the nav pose
to `tests/nav2_fake.FakeNav2`, which speaks the NavigateToPose action (or /goal_pose) the way
bt_navigator does on rmw_zenoh. Every wait is on an event (a state record, a goal arriving), with a
generous cap, never a fixed sleep.
"""

from __future__ import annotations

import json
import math

import pytest

from mapg_robot.msgs import nav2_action as na
from tests.conftest import REPO, free_port
from tests.nav2_fake import FakeNav2, States

GT = REPO / "logs" / "default.gt.json"
CAP_S = 30.0  # an upper bound for a loaded 2-core box, not a timing assertion


class Rig:
    def __init__(self, mode: str = "action", serve_action: bool = True, goal_topic: str | None = None,
                 timeout_s: float = 5.0, variant: str = "jazzy", accept: bool = True, send_goal_hash=None):
        from mapg_robot.bus.session import Bus
        from mapg_robot.config.app import load_config
        from mapg_robot.config.bus import BusConfig
        from mapg_robot.nodes.runtime import Runtime

        ep = f"tcp/127.0.0.1:{free_port()}"
        cfg = load_config(None, environ={})
        cfg.bus = BusConfig(listen=[ep], multicast_scouting=False, domain_id=61)
        cfg.nav2 = cfg.nav2.model_copy(update={"enabled": True, "mode": mode, "answer_timeout_s": timeout_s})
        self.cfg = cfg
        self.rt = Runtime(cfg, ("grounding", "nav2"), map_path=GT)
        self.nav2_bus = Bus(BusConfig(connect=[ep], multicast_scouting=False, domain_id=61, node_name="bt_navigator"))
        self.fake = FakeNav2(self.nav2_bus, serve_action=serve_action, goal_topic=goal_topic, variant=variant,
                             accept=accept, send_goal_hash=send_goal_hash)
        self.states = States()
        self.nav2_bus.subscribe(cfg.nav2.state_topic, "std_msgs/msg/String", self.states)
        self.rt.start()

    def command(self, text: str) -> dict:
        reply = json.loads(self.nav2_bus.query(self.cfg.grounding_node.command_key, text, timeout_s=CAP_S))
        return reply

    def cmd_vel_publishers(self) -> list[str]:
        """rmw_zenoh publisher tokens on /cmd_vel anywhere on the bus."""
        from mapg_robot.bus.keys import EntityKind, parse_liveliness_key

        out = []
        for reply in self.nav2_bus.session.liveliness().get("@ros2_lv/61/**", timeout=2.0):
            if reply.ok is not None:
                info = parse_liveliness_key(str(reply.ok.key_expr))
                if info.kind is EntityKind.PUBLISHER and info.topic == self.cfg.robot.base.cmd_vel_topic:
                    out.append(str(reply.ok.key_expr))
        return out

    def close(self) -> None:
        self.rt.close()
        self.fake.close()
        self.nav2_bus.close()


@pytest.fixture
def rig(request):
    r = Rig(**getattr(request, "param", {}))
    yield r
    r.close()


def _yaw(q) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y ** 2 + q.z ** 2))


def _grounded_goal(rig: Rig, text: str = "go to the fridge"):
    reply = rig.command(text)
    assert reply["status"] == "grounded" and reply["will_move"], reply["message"]
    assert rig.fake.goal_event.wait(CAP_S), "no goal reached Nav2"
    gid, goal = rig.fake.goals[-1]
    x, y, yaw = reply["candidates"][0]
    p = goal.pose
    assert p.header.frame_id == "map"
    assert abs(p.pose.position.x - x) < 1e-6 and abs(p.pose.position.y - y) < 1e-6
    assert abs(math.remainder(_yaw(p.pose.orientation) - yaw, math.tau)) < 1e-6
    assert rig.fake.result_asked.wait(CAP_S), "the bridge never asked for the result"
    return reply, gid


def test_command_goes_to_nav2_progress_and_success(rig):
    reply, gid = _grounded_goal(rig)
    rig.states.wait(lambda d: d["status"] == "moving" and d["command_id"] == reply["command_id"])
    pose = rig.fake.goals[-1][1].pose
    rig.fake.feedback(gid, 2.0, pose)
    rig.fake.feedback(gid, 1.0, pose)
    st = rig.states.wait(lambda d: d["nav2"].get("distance_remaining_m") == 1.0)
    assert st["progress"] == 0.5 and st["nav2"]["goal_id"] == gid.hex() and "1.00 m to go" in st["reason"]
    rig.fake.finish(gid, na.STATUS_SUCCEEDED)
    st = rig.states.wait(lambda d: d["status"] == "arrived")
    assert st["nav2"]["status"] == "succeeded" and st["progress"] == 1.0 and st["source"] == "nav2"
    assert rig.rt.nodes["nav2"].status().level == 0
    assert rig.cmd_vel_publishers() == []  # Nav2 drives; nothing of ours publishes velocities


def test_abort_is_an_error_with_nav2s_code(rig):
    _reply, gid = _grounded_goal(rig)
    rig.fake.finish(gid, na.STATUS_ABORTED, error_code=104)
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"] == "Nav2 aborted the goal (error code 104)"
    assert rig.rt.nodes["nav2"].status().level == 2


def test_stop_cancels_nav2s_goal(rig):
    _reply, gid = _grounded_goal(rig)
    stop = rig.command("stop")
    assert stop["status"] == "stopped"
    assert rig.fake.cancel_event.wait(CAP_S), "Nav2 got no cancel"
    assert rig.fake.cancels == [gid]
    rig.states.wait(lambda d: d["status"] in ("stopped", "cancelled"))


@pytest.mark.parametrize("rig", [{"serve_action": False, "timeout_s": 0.5}], indirect=True)
def test_no_action_server_is_one_sentence_and_nothing_moves(rig):
    reply = rig.command("go to the fridge")
    assert reply["status"] == "grounded"
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"].startswith("Nav2 does not answer: no NavigateToPose action server on /navigate_to_pose")
    assert st["reason"].endswith("nothing moves") and st["reason"].count(". ") == 0
    status = rig.rt.nodes["nav2"].status()
    assert status.level == 2 and status.message == st["reason"]
    assert rig.cmd_vel_publishers() == []


@pytest.mark.parametrize("rig", [{"accept": False}], indirect=True)
def test_rejected_goal(rig):
    rig.command("go to the fridge")
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"].startswith("Nav2 rejected the goal")


@pytest.mark.parametrize("rig", [{"mode": "goal_pose", "serve_action": False, "goal_topic": "/goal_pose"}],
                         indirect=True)
def test_goal_pose_topic(rig):
    reply = rig.command("go to the fridge")
    assert rig.fake.topic_event.wait(CAP_S), "nothing arrived on /goal_pose"
    msg = rig.fake.topic_goals[-1]
    x, y, yaw = reply["candidates"][0]
    assert msg.header.frame_id == "map" and abs(msg.pose.position.x - x) < 1e-6 and abs(msg.pose.position.y - y) < 1e-6
    assert abs(math.remainder(_yaw(msg.pose.orientation) - yaw, math.tau)) < 1e-6
    rig.states.wait(lambda d: d["status"] == "sent")


@pytest.mark.parametrize("rig", [{"mode": "goal_pose", "serve_action": False, "timeout_s": 0.5}], indirect=True)
def test_goal_pose_without_subscriber(rig):
    rig.command("go to the fridge")
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"].startswith("Nav2 does not answer: nothing subscribes to /goal_pose")


@pytest.mark.parametrize("rig", [{"variant": "kilted"}], indirect=True)
def test_kilted_result_found_by_its_hash(rig):
    _reply, gid = _grounded_goal(rig)
    rig.fake.finish(gid, na.STATUS_ABORTED, error_code=9901, error_msg="no valid path")
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"] == "Nav2 aborted the goal (error code 9901: no valid path)"
    assert rig.rt.nodes["nav2"].client.variant == "kilted"


@pytest.mark.parametrize("rig", [{"mode": "both", "goal_topic": "/goal_pose"}], indirect=True)
def test_both_sends_the_pose_and_follows_the_action(rig):
    _reply, gid = _grounded_goal(rig)
    assert rig.fake.topic_event.wait(CAP_S), "nothing arrived on /goal_pose"
    rig.fake.finish(gid, na.STATUS_SUCCEEDED)
    rig.states.wait(lambda d: d["status"] == "arrived")


def test_a_new_command_preempts_and_the_old_result_is_ignored(rig):
    _reply, first = _grounded_goal(rig, "go to the fridge")
    rig.fake.goal_event.clear()
    rig.fake.result_asked.clear()
    reply2, second = _grounded_goal(rig, "go to the bed")
    assert second != first
    rig.fake.finish(first, na.STATUS_ABORTED, error_code=1)  # Nav2 ends the pre-empted goal
    rig.fake.finish(second, na.STATUS_SUCCEEDED)
    st = rig.states.wait(lambda d: d["status"] == "arrived")
    assert st["command_id"] == reply2["command_id"]
    assert not any(d["status"] == "error" for d in rig.states.docs)


@pytest.mark.parametrize("rig", [{"send_goal_hash": "RIHS01_" + "ab" * 32}], indirect=True)
def test_another_goal_definition_is_one_sentence(rig):
    rig.command("go to the fridge")
    st = rig.states.wait(lambda d: d["status"] == "error")
    assert st["reason"].startswith("Nav2's /navigate_to_pose/_action/send_goal has type hash RIHS01_abababababab...")
    assert st["reason"].endswith("nothing moves") and not rig.fake.goals


def test_exiting_cancels_the_goal_nav2_drives(rig):
    _reply, gid = _grounded_goal(rig)
    rig.states.wait(lambda d: d["status"] == "moving")
    rig.rt.close()  # what Ctrl-C / SIGTERM end in: Nav2 must stop the base it drives for us
    assert rig.fake.cancel_event.wait(CAP_S) and rig.fake.cancels == [gid]
