"""One edge process serving several robots: a Runtime per robot config, all on one Zenoh session.

    python -m mapg_robot.bench.fleet_edge robot1.yaml robot2.yaml --nodes mapping,grounding,planner [--map GT]

Each config names its robot's namespace (robot.namespace); the runtimes share the session of the
first config's bus through namespace views (Bus.in_namespace), one interpreter and one GIL. Runs until
SIGTERM / SIGINT, then closes every runtime. The `edge="shared"` layout of bench/fleet.py.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading


def main(argv: list[str] | None = None) -> int:
    from mapg_robot.bus import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.runtime import Runtime, parse_nodes

    ap = argparse.ArgumentParser(prog="fleet_edge")
    ap.add_argument("configs", nargs="+")
    ap.add_argument("--nodes", default="mapping,grounding,planner")
    ap.add_argument("--map", default=None)
    args = ap.parse_args(argv)
    stop = threading.Event()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.set())
    runtimes: list[Runtime] = []
    try:
        cfgs = [load_config(p) for p in args.configs]
        bus = Bus(cfgs[0].bus.model_copy(update={"namespace": "/", "node_name": "mapg_edge"}))
        for cfg in cfgs:
            runtimes.append(Runtime(cfg, parse_nodes(args.nodes), map_path=args.map,
                                    bus=bus.in_namespace(cfg.robot.namespace)))
        for rt in runtimes:
            rt.start()
        while not stop.wait(0.5):
            pass
    except MapgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        for rt in runtimes:
            rt.close()
    bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
