"""Issue 17: the edge's presence is back on the robot after each of several 5 s outages (root only).

The routers of the split deployment on the emulated Wi-Fi (bench/deploy_link.py): the edge's talker declares a
presence token as a mapg node does, the robot's talker watches it as the control node does (bus/presence.py).
In 2 of 6 multi-outage runs of `mapg bench deploy --edge live --outage 5` the control node's watch kept the edge's
nodes "gone" after the link came back, with their data arriving. The watch now re-queries the tokens while a name
is gone; tests/test_bus_presence_requery.py shows that a missed PUT is made good. This rig did not lose the PUT
itself in 53 outages (with and without extra declarations or Zenoh's 5 s block close): it checks that presence
comes back with the data after every outage, the property the control node needs. About 45 s: slow.
"""

from __future__ import annotations

import time

import pytest

from mapg_robot.bench.netns import netns_unavailable

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
#: the edge's presence back within this long after the link (measured 0.26-2.2 s; data 0.28-2.3 s)
BACK_S = 4.0
OUTAGES = 4


@pytest.mark.slow
def test_the_edges_presence_is_back_after_every_outage(tmp_path):
    from mapg_robot.bench.deploy_link import LinkPair

    # a node set's declarations (re-sent on every reconnection) and 50 Hz must-not-drop samples queued
    with LinkPair(tmp_path, event_hz=50.0, env={"LINKTEST_DECLS": "200"}) as lp:
        outs = []
        for i in range(OUTAGES):
            if i:
                time.sleep(2.0)
            outs.append(lp.recovery(5.0, presence_s=BACK_S))
    print(outs)
    for out in outs:
        assert out["presence"] != "kept", out  # the outage did take the edge's token away
        assert out["presence"] is not None and out["presence"] <= BACK_S, out
