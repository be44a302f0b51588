"""nodes/heap.py: the runtime's heap frozen out of full collections while held, given back after."""

from __future__ import annotations

import gc

from tests.conftest import wait_for


def _collected(obj) -> bool:
    """Whether the cyclic collector still visits `obj` (frozen objects are in no generation)."""
    return any(o is obj for o in gc.get_objects())


class _Thing:
    pass


def test_frozen_while_held_back_after_the_last_release():
    from mapg_robot.nodes import heap

    h0 = heap.holders()  # 0 unless another test left a runtime open
    before = _Thing()
    assert _collected(before)
    heap.freeze()
    heap.freeze()  # a second holder (the runtime's warm freeze)
    try:
        after = _Thing()
        assert not _collected(before) and _collected(after)  # only what lived at the freeze is out
        heap.release()
        assert not _collected(before)  # one holder left
    finally:
        heap.release()
    assert heap.holders() == h0
    if h0 == 0:
        assert _collected(before) and gc.get_freeze_count() == 0
        heap.release()  # one too many: nothing happens
        assert heap.holders() == 0 and _collected(before)


def test_the_runtime_freezes_at_start_and_once_its_nodes_are_warm_and_gives_back_on_close():
    from mapg_robot.nodes import heap
    from tests.test_node_runtime import fixed_map_rig, running

    h0 = heap.holders()
    rig = fixed_map_rig(33, nodes=("grounding", "planner"))
    try:
        with running(rig):
            grounding, planner = rig.runtime.nodes["grounding"], rig.runtime.nodes["planner"]
            wait_for(lambda: grounding.warm.is_set() and planner.warm.is_set(), 20.0, "both nodes' warm-up")
            wait_for(lambda: heap.holders() == h0 + 2, 10.0, "the runtime's second freeze")
            warm = planner.warm_up
            assert warm.get("ms") is not None and warm["points"] > 1, warm  # it planned, smoothed and encoded
            assert rig.inbox["trajectory"].items() == [] and planner.planned == 0  # and sent nothing
            assert grounding.handled == 0 and rig.inbox["result"].items() == []
    finally:
        rig.close()
    assert heap.holders() == h0 and (h0 > 0 or gc.get_freeze_count() == 0)


class _FailingNode:
    """A node that starts, never warms up, and whose close raises."""

    def __init__(self):
        import threading

        self.warm, self.stop_event, self.failure = threading.Event(), threading.Event(), None

    def start(self):
        pass

    def stop(self):
        self.stop_event.set()

    def close(self):
        raise RuntimeError("close failed")


def test_a_node_whose_close_raises_still_gives_the_heap_back():
    import pytest

    from mapg_robot.config.app import load_config
    from mapg_robot.nodes import heap
    from mapg_robot.nodes.runtime import Runtime

    class _Bus:
        closed = False

    h0 = heap.holders()
    rt = Runtime(load_config(None, environ={}), nodes=(), bus=_Bus())
    rt.nodes["failing"] = _FailingNode()
    rt.start()
    assert heap.holders() == h0 + 1
    with pytest.raises(RuntimeError, match="close failed"):
        rt.close()
    assert heap.holders() == h0 and (h0 > 0 or gc.get_freeze_count() == 0)
    with pytest.raises(RuntimeError, match="close failed"):
        rt.close()  # again: nothing more released
    assert heap.holders() == h0
