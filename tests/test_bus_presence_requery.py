"""Issue 17: a node whose presence DELETE reached a watch although its token is alive counts back (bus/presence.py).

After the robot's and the edge's routers lost each other and reconnected, the control node's watch was sometimes
left with the DELETE of a token that was alive again (its PUT came before the old transport's DELETE, or not
again): "grounding, mapping, planner gone" until the end of the run, every trajectory refused. The watch asks
Zenoh for the live tokens while a name is gone (`liveliness().get`) and counts an answering one back.

Real Zenoh on loopback: the token is real and alive; only the out-of-order DELETE is handed to the watch as the
Zenoh callback would have delivered it (the reordering itself needs routers reconnecting under load: see
tests/test_deploy_netns_presence.py). Without the re-query the name stays gone.
"""

from __future__ import annotations

import threading

import pytest

from tests.conftest import free_port, loopback_bus_config, wait_until


def _bus(endpoint: str, listen: bool, name: str):
    from mapg_robot.bus.session import Bus

    return Bus(loopback_bus_config(endpoint, name, listen, 43))


def test_a_live_token_whose_delete_arrived_counts_back_and_a_gone_one_stays_gone(loopback_endpoint):
    from mapg_robot.bus.presence import PresenceWatch, declare_presence

    events: list[tuple[str, bool]] = []
    changed = threading.Event()

    def on_change(name: str, alive: bool) -> None:
        events.append((name, alive))
        changed.set()

    with _bus(loopback_endpoint, True, "watcher") as a, _bus(loopback_endpoint, False, "edge") as b:
        declare_presence(b, "planner")
        mapping = declare_presence(b, "mapping")
        watch = PresenceWatch(a, on_change, requery_s=0.2)
        assert wait_until(lambda: watch.alive() == {"planner", "mapping"}, 5.0)
        # the DELETE the routers delivered after the token's PUT (the token itself never went)
        watch._apply("planner", b.zid, False)
        assert watch.lost() == {"planner"} and ("planner", False) in events
        assert wait_until(lambda: ("planner", True) in events[events.index(("planner", False)):], 5.0), events
        assert watch.lost() == set() and watch.restored == 1
        # a token that really went stays gone however often the watch asks
        mapping.close()
        assert wait_until(lambda: watch.lost() == {"mapping"}, 5.0)
        asked = watch.requeries
        assert wait_until(lambda: watch.requeries >= asked + 3, 5.0)
        assert watch.lost() == {"mapping"} and watch.restored == 1
        watch.close()


def test_a_delete_during_the_query_wins_over_its_answer(loopback_endpoint):
    """The answer of a query sent before a token's DELETE arrived does not bring the token back."""
    from mapg_robot.bus.presence import PresenceWatch, declare_presence

    with _bus(loopback_endpoint, True, "watcher") as a, _bus(loopback_endpoint, False, "edge") as b:
        declare_presence(b, "planner")
        watch = PresenceWatch(a, requery_s=60.0)  # no periodic query in this test
        assert wait_until(lambda: watch.alive() == {"planner"}, 5.0)
        asked_at = watch._seq  # a query goes out now ...
        watch._apply("planner", b.zid, False)  # ... a DELETE arrives while it is out ...
        assert watch._apply("planner", b.zid, True, asked_at) is False  # ... its answer is dropped
        assert watch.lost() == {"planner"}
        assert watch.requery() == 1 and watch.lost() == set()  # a query sent after the DELETE: the token is alive
        watch.close()


def test_a_re_query_period_must_be_positive():
    from mapg_robot.bus.presence import PresenceWatch
    from mapg_robot.errors import MapgError

    with _bus(f"tcp/127.0.0.1:{free_port()}", True, "w") as a, pytest.raises(MapgError, match="not a period"):
        PresenceWatch(a, requery_s=0.0)
