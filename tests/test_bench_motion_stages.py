"""bench/motion_live.stages: one command's time split by stage from the nodes' records (known answers)."""

from __future__ import annotations


def _outcome(**plan):
    from mapg_robot.bench.motion_live import Outcome

    result = {"stamp_ns": 1_000_002_000_000, "waited_ms": 1.0, "elapsed_ms": 10.0, "timings_ms": {"parse": 2.5}}
    p = {"received_ns": 1_000_015_000_000, "waited_ms": 1.0, "plan_ms": 30.0, "smooth_ms": 10.0, "publish_ms": 5.0,
         "total_ms": 50.0, **plan}
    return Outcome("go to the sofa", result, p, object(), 0.0, 0.070, sent_ns=1_000_000_000_000)


def test_the_stages_of_a_command_add_up_to_its_latency():
    from mapg_robot.bench.motion_live import stages

    st = stages(_outcome())
    # sent at 0; the grounding node has it at 2 ms, waits 1, grounds 10 (parse 2.5 of it) -> done at 13;
    # the planner has the goal at 15 (2 ms of result, goal messages and hop), 50 ms to the trajectory's
    # publish (queue 1, plan 30, smooth 10, CDR + publish 5: 4 ms other), which reaches the probe at 70
    assert st == {"to_grounding": 2.0, "grounding_queue": 1.0, "parse": 2.5, "grounding": 10.0, "to_planner": 2.0,
                  "planner_queue": 1.0, "plan": 30.0, "smooth": 10.0, "publish": 5.0, "planner_other": 4.0,
                  "to_robot": 5.0}
    parts = sum(v for k, v in st.items() if k != "parse")  # parse is inside grounding
    assert abs(parts - 70.0) < 1e-9


def test_a_command_without_the_records_has_no_stages_and_the_table_skips_it():
    from mapg_robot.bench.motion_live import stage_table, stages

    old = _outcome(received_ns=None)  # a planner that does not say when the goal came
    assert stages(old) is None
    table = stage_table([old, _outcome()])
    assert table["plan"] == {"p50": 30.0, "p95": 30.0, "max": 30.0} and table["to_robot"]["max"] == 5.0
    assert stage_table([old]) == {}


class _Node:
    def __init__(self, warm: bool):
        import threading

        self.has_map, self.ready, self.warm = True, True, threading.Event()
        if warm:
            self.warm.set()


def _rig(grounding_warm: bool, planner_warm: bool):
    from types import SimpleNamespace

    from mapg_robot.bench.motion_live import LiveRig

    rig = LiveRig.__new__(LiveRig)  # only its runtime's nodes are read
    rig.runtime = SimpleNamespace(nodes={"grounding": _Node(grounding_warm), "planner": _Node(planner_warm)})
    return rig


def test_wait_ready_waits_for_the_nodes_warm_up_events_not_a_fixed_sleep():
    import pytest

    from mapg_robot.errors import MapgError

    _rig(True, True).wait_ready(5.0)  # both warm: ready
    for g, p, name in ((False, True, "grounding"), (True, False, "planner")):
        with pytest.raises(MapgError, match=f"the {name} node's warm-up"):
            _rig(g, p).wait_ready(0.2)
