"""A sample on a stop topic goes twice, express (bus/endpoints.py), and a Bus subscriber gets it once.

On loopback, real sessions: a raw Zenoh subscriber on the STOP's rmw_zenoh key sees each STOP twice with the
same attachment (gid, sequence number), the Bus's own subscriber once; a sample on another topic goes once.
Why the copy (a lost lone segment waits for TCP's timer): tests/test_deploy_netns_stop.py.
"""

from __future__ import annotations

import threading

from mapg_robot.bus import Bus
from mapg_robot.bus.keys import EVENT_QOS, topic_key
from mapg_robot.config.bus import BusConfig
from tests.conftest import free_port, wait_for

EMPTY, STRING = "std_msgs/msg/Empty", "std_msgs/msg/String"


def test_a_stop_goes_twice_and_a_bus_subscriber_gets_it_once():
    from mapg_robot.msgs.nav import string_msg
    from mapg_robot.msgs.typestore import msg_class

    ep = f"tcp/127.0.0.1:{free_port()}"
    hub = BusConfig(domain_id=47, listen=[ep], join_taken_loopback=False)
    with Bus(hub) as a, Bus(BusConfig(domain_id=47, mode="client", connect=[ep])) as b:
        assert "/mapg/stop" in hub.security.roles.stop_topics
        raw: dict[str, list[bytes]] = {"stop": [], "chatter": []}
        lock = threading.Lock()

        def keep(name):
            def on_sample(s):
                with lock:
                    raw[name].append(s.attachment.to_bytes())
            return on_sample

        subs = [b.session.declare_subscriber(topic_key(47, "/mapg/stop", EMPTY), keep("stop")),
                b.session.declare_subscriber(topic_key(47, "/chatter", STRING), keep("chatter"))]
        got: list[int] = []
        b.subscribe("/mapg/stop", EMPTY, lambda _m, info: got.append(info.attachment.sequence_number), EVENT_QOS)
        stop, chatter = a.publisher("/mapg/stop", EMPTY, EVENT_QOS), a.publisher("/chatter", STRING, EVENT_QOS)
        assert stop.wait_for_subscribers(10.0) and chatter.wait_for_subscribers(10.0)
        for _ in range(3):
            stop.publish(msg_class(EMPTY)())
            chatter.publish(string_msg("hi"))
        wait_for(lambda: len(raw["stop"]) >= 6 and len(raw["chatter"]) >= 3 and len(got) >= 3, 10.0, "the samples")
        for s in subs:
            s.undeclare()
    assert len(raw["stop"]) == 6 and raw["stop"][0::2] == raw["stop"][1::2], raw  # each STOP twice, same attachment
    assert len(raw["chatter"]) == 3, raw  # another topic: once
    assert got == [1, 2, 3], got  # the Bus's subscriber: each STOP once
