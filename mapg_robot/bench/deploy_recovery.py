"""After an outage of the robot's link (`Deployment.outage`): how the split deployment came back.

    out = d.outage(5.0, watch_s=0.0)
    rec = recovery(d, out)        # {"routers": "reconnected", "reconnect_s": 2.9, "pose_s": 3.5, ...}

Times are seconds after the link came back (`out["back"]`; negative: during the outage). Measured:
- the routers: each `mapg bus router` prints a line when a transport to another router opens or closes
  (bus/router.py); "reconnected" when the edge's router lost the robot's and connected to it again after the
  cut, "kept" when neither router lost the other (TCP carried the transport over the outage), "down" when the
  edge's router has not connected again by the deadline ("unknown": it never reported its first connection).
  With Zenoh's 10 s lease TCP's retransmissions backed off during an outage (the timeout doubles: after a
  5 s cut the next one is seconds away), so after 5 s nothing crossed for another 3.5-5.7 s once the link was
  back (measured): either the retransmission got through first and the transport was kept (what was queued
  then delivered, seconds old), or the robot router's queue towards the edge, full of reliable samples, stayed
  blocked longer than Zenoh's `wait_before_close` (5 s) and Zenoh closed the transport ("Unable to push non
  droppable network message ... Closing transport!" with RUST_LOG=zenoh_transport=debug). The routers' lease
  is now 2 s (bus/router.py LinkTiming): the transport closes ~2 s into such an outage and the edge's router
  connects again a few hundred ms after the link is back (bench/deploy_link.py measures that alone);
- localisation back: the first mapping pose on the robot younger than deploy_probe.POSE_SILENCE_S (the pose the
  control node follows), and the first of any age after the silence with its age (one queued during the outage
  is seconds old: the control node, timing poses by their stamps, does not follow it);
- the operator's console: its link pings answered again (console/link.py);
- replayed motion: moving Twists the robot got from the zero after the cut until now, and the trajectories it got
  since the cut (a queued command or plan replayed would show as either).
"""

from __future__ import annotations

import re
import time
from datetime import datetime
from typing import TYPE_CHECKING, Any

from mapg_robot.bench.deploy_probe import POSE_SILENCE_S

if TYPE_CHECKING:
    from mapg_robot.bench.deploy import Deployment

_LINK = re.compile(r"^(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3})Z router ([0-9a-f]+) (connected|lost)$")


def router_links(d: Deployment, name: str) -> list[tuple[float, str, bool]]:
    """(monotonic s, zid, up) of every router link line `name`'s `mapg bus router` printed ("router", "edge_router")."""
    return parse_links(d.log(name))


def parse_links(text: str) -> list[tuple[float, str, bool]]:
    """(monotonic s, zid, up) of every router link line in a `mapg bus router`'s output `text`."""
    offset = time.time() - time.monotonic()  # one kernel: the wall and monotonic clocks of every namespace
    out = []
    for line in text.splitlines():
        m = _LINK.match(line.strip())
        if m:
            wall = datetime.fromisoformat(m.group(1) + "+00:00").timestamp()
            out.append((wall - offset, m.group(2), m.group(3) == "connected"))
    return out


def _since(d: Deployment, name: str, t: float, up: bool) -> float | None:
    return next((ts for ts, _z, u in router_links(d, name) if ts > t and u == up), None)


def recovery(d: Deployment, out: dict[str, Any], timeout_s: float = 30.0, watch_s: float = 2.0) -> dict[str, Any]:
    """How `d` came back after `out` (Deployment.outage's result), waiting up to `timeout_s` after the link came
    back for the robot's first fresh pose and the console's pings, then `watch_s` more for replayed motion."""
    from mapg_robot.bench.deploy import moving, zero

    cut, back = out["cut"], out["back"]
    rel = lambda t: None if t is None else round(t - back, 3)  # noqa: E731
    fresh = d.base.wait_for(lambda e: e["ev"] == "pose" and e["t"] > cut and e["age_s"] <= POSE_SILENCE_S,
                            max(0.0, back + timeout_s - time.monotonic()))
    console = None
    while console is None and time.monotonic() < back + timeout_s:
        if d.link_fresh(2.0):
            console = time.monotonic()
        else:
            time.sleep(0.05)  # the console's own pings decide; this only asks it
    routers, edge_up, lost = None, None, (_since(d, "router", cut, False), None)
    if d.edge_mode == "live":
        edge_up, lost = _since(d, "edge_router", cut, True), (lost[0], _since(d, "edge_router", cut, False))
        if _since(d, "edge_router", float("-inf"), True) is None:
            routers = "unknown"  # the edge's router never reported its first link: nothing to tell from
        else:
            routers = "kept" if lost == (None, None) else "reconnected" if edge_up is not None else "down"
    time.sleep(watch_s)  # anything queued during the outage would move the base by now
    z = d.base.wait_for(lambda e: zero(e) and e["t"] > cut, 0.0)
    t0 = z["t"] if z is not None else cut
    first = next(iter(d.base.after(cut, "pose")), None)  # the first after the silence, of any age
    return {"routers": routers, "lost_s": rel(min((t for t in lost if t is not None), default=None)),
            "reconnect_s": rel(edge_up), "pose_s": rel(None if fresh is None else fresh["t"]),
            "first_pose_s": rel(None if first is None else first["t"]),
            "first_pose_age_s": None if first is None else round(first["age_s"], 3), "console_s": rel(console),
            "replayed": sum(moving(e) for e in d.base.after(t0, "twist")),
            "trajectories": len(d.base.after(cut, "traj"))}
