"""Issue 17: under TLS the robot's router no longer keeps the edge router's dead transport past the outage (root).

The live edge under the secure profile (bench/deploy.py, bench/deploy_edge.py), three 5 s outages of the robot's
link while it drives. Traced (RUST_LOG=zenoh_transport=debug on the robot's router): the lease ended the edge
router's transport 2 s into the outage ("RX task failed ... expired"), but closing its TLS link then waited for
the socket, whose send buffer the robot's data had filled, until TCP's next (backed-off) retransmission after the
link was back, 3.2-6.1 s after the lease. Meanwhile the edge router's reconnection joined that stale transport
and was closed with it: the robot's fresh pose came back 3.5 s (or not within 30 s) after the link in 2 of 4
outages. With the hosts' kernels giving up a connection after 3 retransmissions (net.ipv4.tcp_retries2=3,
about 3 s of silence) the dead socket errors out during the outage, the close returns at once (1.9-2.1 s after
the lease) and the reconnection gets a fresh transport: fresh pose 0.47-0.53 s after the link in 4 of 4.
"""

from __future__ import annotations

import pytest

from mapg_robot.bench.netns import netns_unavailable

REASON = netns_unavailable()
#: the robot's first fresh pose after the link is back (0.47-0.53 s measured; 3.5 s and never without the setting)
FRESH_S = 1.5


@pytest.mark.slow  # the secure live edge with three outages: 1.5-3 minutes
@pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
def test_the_tls_edge_is_back_soon_after_each_of_three_outages(tmp_path):
    from mapg_robot.bench.deploy_measure import measure

    res = measure(tmp_path, n=1, outages=(5.0, 5.0, 5.0), secure=True, meter_s=0.0, edge="live", tcp_retries2=3,
                  progress=print)
    for o in res["outages"]:
        assert "error" not in o, o
        assert o["replayed"] == 0 and o["trajectories"] == 0, o
        assert o["pose_s"] is not None and o["pose_s"] <= FRESH_S, o
