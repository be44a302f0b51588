"""Issue 17: a STOP from a console across a lossy link is not held up by TCP's retransmission timer (root only).

The console's place is a client of the robot's router across the emulated Wi-Fi that sends little besides its
pings (bench/deploy_link.py's operator talker). A STOP is then one small TCP segment with nothing behind it:
when the link loses it, only TCP's loss probe or retransmission timer resends it (130-390 ms measured). The
bus puts a sample on a stop topic twice, express (bus/endpoints.py): the copy behind it makes the robot's end
acknowledge out of order and TCP resends the lost segment within about a round trip. The link here loses 5 %
of packets each way (the Wi-Fi shape otherwise) so that enough STOPs are hit: without the copy 13 of 300 took
over 100 ms (p99 215 ms, max 386 ms), with it 1 of 300 (p99 62 ms): both copies lost. About 35 s: slow.
"""

from __future__ import annotations

import pytest

from mapg_robot.bench.netns import WIFI, LinkShape, netns_unavailable

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")
LOSSY = LinkShape(delay_ms=WIFI.delay_ms, jitter_ms=WIFI.jitter_ms, loss_pct=5.0, rate_mbit=WIFI.rate_mbit)
STOPS, SLOW_S = 150, 0.1


@pytest.mark.slow
def test_a_lost_stop_is_resent_within_about_a_round_trip(tmp_path):
    from mapg_robot.bench.deploy_link import LinkPair

    with LinkPair(tmp_path, edge_router=False, shape=LOSSY) as lp:
        # one STOP per 0.2 s: longer than TCP's loss probe, so a lost one is not rescued by the next STOP
        ages = lp.stop_latency(STOPS, period_s=0.2)
    assert all(a is not None for a in ages), ages  # every STOP arrived
    slow = sorted(round(1e3 * a) for a in ages if a > SLOW_S)
    print(f"{STOPS} STOPs at {LOSSY.loss_pct:g} % loss: median {1e3 * sorted(ages)[STOPS // 2]:.1f} ms, "
          f"over {1e3 * SLOW_S:g} ms: {slow}")
    assert len(slow) <= 2, slow  # 0.5 expected with the copy, 6.5 without it
