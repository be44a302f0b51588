"""Probes of a split deployment, one per host (`python -m mapg_robot.bench.deploy_probe ROLE [CONFIG]`).

The bus is the config's (MAPG_* environment). Every event is one JSON line on stdout with `t`, the
system-wide CLOCK_MONOTONIC (s), so lines from probes in different network namespaces compare:

- `base` (robot): what reaches the base: {"ev": "twist", "v": [vx, vy, wz]} per /cmd_vel sample (and
  {"ev": "teleop", "v"} per teleop intent on control_node.teleop_topic, as the control node gets it),
  {"ev": "traj", "end": [x, y]} per trajectory the robot receives (its last point), {"ev": "state",
  "status", "reason"} per change of the control node's state, {"ev": "pose", "xy", "age_s", "gap_s"} once a
  second of mapping_node.pose_topic (the pose the control node follows), and at once for the first pose after a
  receipt gap over POSE_SILENCE_S and the first one younger than that after older ones; stdin "speed" ->
  {"ev": "speed", "speed": m/s, "pose": [x, y, yaw] true} (the simulator's status); "truth PATH" -> the
  simulator's ground-truth document of the run so far (its trajectory and objects) written to PATH, then
  {"ev": "truth", "path", "rows"};
- `localiser` (edge): the edge's localisation stand-in: each simulator ground-truth pose is published
  again, stamp kept, on mapping_node.pose_topic (as the mapping node on the edge would), so the pose
  the robot's control node follows crosses the link;
- `console` (operator): the consoles' client (console/client.py); stdin "cmd TEXT" -> {"ev": "sent"},
  then {"ev": "reply", "status": ...} ("cmd! TEXT": without the console's link check); "link" ->
  {"ev": "link", "fresh": the grounding node answered a ping lately, ...}; "stop" -> {"ev": "stop"} just before the stop goes out; "nodes" ->
  {"ev": "nodes", "alive": [...]} (presence tokens); "view" -> {"ev": "view", "map": {frame, shape} | null,
  "pose", "goal": [x, y, yaw] | null} (what the console shows);
  "drive F L T SECONDS" -> the consoles' teleop intent for SECONDS, then {"ev": "drove"}; every plan result ->
  {"ev": "plan", "plan_ms": ...}.

- `meter` (edge): every topic's messages/s and bytes/s as received there; see `meter()`
  (`meter CONFIG TOPIC[,TOPIC]`: only those topics);
- `gaps` (robot or edge): receipt gaps of map -> odom, the mapping pose and /odom; see `gaps()`;
- `intruder EP[,EP] CA|- SECONDS` (operator): no credentials at all; see `intruder()`.

Each prints {"ev": "ready"} once its session is open and its subscriptions declared, and ends on EOF.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from typing import Any

_OUT = threading.Lock()
#: a receipt gap (s) of the mapping pose on the robot that counts as a silence (the base probe emits the pose
#: that ends it, and the first one younger than this after older ones: when localisation is back after an outage)
POSE_SILENCE_S = 0.25


def emit(ev: str, **fields: Any) -> None:
    line = json.dumps({"ev": ev, "t": time.monotonic(), **fields})
    with _OUT:
        sys.stdout.write(line + "\n")
        sys.stdout.flush()


def base(cfg, bus) -> None:
    twist = "geometry_msgs/msg/Twist" if cfg.robot.base.cmd_vel_type == "Twist" else "geometry_msgs/msg/TwistStamped"

    def on_twist(msg: Any, _info: Any) -> None:
        m = getattr(msg, "twist", msg)
        emit("twist", v=[m.linear.x, m.linear.y, m.angular.z])

    bus.subscribe(cfg.robot.base.cmd_vel_topic, twist, on_twist)

    def on_teleop(msg: Any, _info: Any) -> None:  # a console's intent as the control node receives it
        emit("teleop", v=[msg.linear.x, msg.linear.y, msg.angular.z])

    bus.subscribe(cfg.control_node.teleop_topic, "geometry_msgs/msg/Twist", on_teleop)

    def on_traj(msg: Any, _info: Any) -> None:  # age = its t = 0 (the stamp of the pose it starts from) to now
        end = msg.points[-1].transforms[0].translation if msg.points and msg.points[-1].transforms else None
        emit("traj", age_s=time.time() - (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec),
             end=None if end is None else [end.x, end.y])

    bus.subscribe(cfg.planner_node.trajectory_topic, "trajectory_msgs/msg/MultiDOFJointTrajectory", on_traj)
    last = [None]

    def on_state(msg: Any, _info: Any) -> None:  # the control node's status changes (following, stale, ...)
        doc = json.loads(msg.data)
        key = (doc.get("status"), doc.get("reason"))
        if key != last[0]:
            last[0] = key
            emit("state", status=key[0], reason=key[1], error=doc.get("last_error"))

    bus.subscribe(cfg.control_node.state_topic, "std_msgs/msg/String", on_state)
    last_pose = {"emitted": -1.0, "received": None, "age_s": 0.0}

    def on_pose(msg: Any, _info: Any) -> None:  # the pose the control node follows (edge's): once a second, and
        now = time.monotonic()  # the first after a silence, and the first fresh one after stale ones (an outage)
        st, p = msg.header.stamp, msg.pose.position
        age = time.time() - (st.sec + 1e-9 * st.nanosec)
        prev, prev_age = last_pose["received"], last_pose["age_s"]
        gap = None if prev is None else now - prev
        last_pose.update(received=now, age_s=age)
        if (now - last_pose["emitted"] >= 1.0 or (gap is not None and gap > POSE_SILENCE_S)
                or (prev_age > POSE_SILENCE_S >= age)):
            last_pose["emitted"] = now
            emit("pose", frame=msg.header.frame_id, xy=[p.x, p.y], age_s=age, gap_s=gap)

    bus.subscribe(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped", on_pose)
    emit("ready")
    for line in sys.stdin:
        if line.strip() == "speed":
            try:
                st = bus.query_json(cfg.sim.live.status_key, timeout_s=2.0)
                emit("speed", speed=float(st["speed"]), pose=st["pose"])
            except Exception as exc:  # the simulator busy: say so, the caller asks again
                emit("speed", error=str(exc))
        elif line.startswith("truth "):  # the simulator's ground truth of the run so far, written to a file
            path = line.split(" ", 1)[1].strip()
            try:
                doc = bus.query_json(cfg.sim.live.scene_graph_key, timeout_s=10.0)
                with open(path, "w") as f:
                    json.dump(doc, f)
                emit("truth", path=path, rows=len(doc.get("trajectory", [])))
            except Exception as exc:
                emit("truth", error=str(exc))


def localiser(cfg, bus) -> None:
    pub = bus.publisher(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped")
    bus.subscribe(cfg.sim.live.ground_truth_topic, "geometry_msgs/msg/PoseStamped", lambda msg, _i: pub.publish(msg))
    emit("ready")
    for _line in sys.stdin:
        pass


def console(cfg, bus) -> None:
    from mapg_robot.console.client import ConsoleClient

    client = ConsoleClient(bus, cfg)
    client.on("plan_result", lambda _k, v: emit("plan", status=v.get("status"), message=v.get("message"),
                                                plan_ms=v.get("plan_ms"), smooth_ms=v.get("smooth_ms"),
                                                total_ms=v.get("total_ms"), waited_ms=v.get("waited_ms"),
                                                publish_ms=v.get("publish_ms"),
                                                goal_stamp_ns=v.get("goal_stamp_ns")))
    emit("ready")
    for line in sys.stdin:
        cmd, _, text = line.strip().partition(" ")
        if cmd in ("cmd", "cmd!"):  # cmd!: sent even when the link looks down (the node's age check decides)
            emit("sent", text=text, wall_ns=time.time_ns())
            reply = client.send_command(text, timeout_s=30.0, check_link=cmd == "cmd")
            emit("reply", status=reply.get("status"), will_move=reply.get("will_move"), kind=reply.get("kind"),
                 message=reply.get("message") or reply.get("error"), stamp_ns=reply.get("stamp_ns"),
                 elapsed_ms=reply.get("elapsed_ms"), timings_ms=reply.get("timings_ms"), wall_ns=time.time_ns())
        elif cmd == "link":  # is the grounding node answering the console's pings (console/link.py)
            age = client.link.last_answer_age_s()
            emit("link", answer_age_s=age, fresh=age is not None and age <= cfg.console.link_fresh_s,
                 offset=client.link.offset())
        elif cmd == "view":  # what the console shows: the map (its frame, size) and the robot's pose in it
            grid, pose, goal = client.latest.map, client.latest.pose_xyyaw, client.latest.goal_pose_xyyaw
            emit("view", map=None if grid is None else {"frame": grid.frame_id, "shape": list(grid.grid.shape),
                                                        "stamp_ns": grid.stamp_ns},
                 pose=None if pose is None else [float(v) for v in pose],
                 goal=None if goal is None else [float(v) for v in goal])
        elif cmd == "drive":  # the consoles' teleop: "drive FORWARD LEFT TURN SECONDS" (fractions), then zero
            f, left, turn, secs = (float(v) for v in text.split())
            end = time.monotonic() + secs
            while time.monotonic() < end:
                client.teleop.send(f, left, turn)
                time.sleep(1.0 / cfg.console.teleop_hz)
            client.teleop.send(0.0, 0.0, 0.0)
            emit("drove")
        elif cmd == "stop":
            emit("stop")
            client.stop("deploy probe")
        elif cmd == "nodes":  # the pipeline nodes alive on the bus (presence tokens, bus/presence.py)
            try:
                replies = bus.session.liveliness().get("mapg/nodes/**", timeout=2.0)
                emit("nodes", alive=sorted({str(r.ok.key_expr).split("/")[-2] for r in replies if r.ok is not None}))
            except Exception as exc:
                emit("nodes", alive=[], error=str(exc))
    client.close()


def intruder(cfg, endpoints: list[str], ca: str | None, duration_s: float) -> None:
    """Bare Zenoh sessions without credentials (one per endpoint; TLS ones trust the CA but show no
    certificate) that put 9.99 m/s on /cmd_vel and as a teleop intent, and a command, subscribe to everything and query the
    command, simulator and scene-graph keys for `duration_s`; then {"ev": "intruder", received, replies}."""
    import zenoh

    from mapg_robot.bus import keys
    from mapg_robot.msgs.nav import string_msg, twist_msg
    from mapg_robot.msgs.typestore import serialize

    d = cfg.bus.domain_id
    twist = serialize(twist_msg(9.99, 0.0, 0.0), "geometry_msgs/msg/Twist")
    puts = [(keys.topic_key(d, cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist"), twist),
            (keys.topic_key(d, cfg.control_node.teleop_topic, "geometry_msgs/msg/Twist"), twist),
            (keys.topic_key(d, cfg.grounding_node.command_topic, "std_msgs/msg/String"),
             serialize(string_msg("go to the fridge"), "std_msgs/msg/String"))]
    own = {p for _k, p in puts}
    received, replies, sessions = [], [], []
    for ep in endpoints:
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("peer"))
        conf.insert_json5("connect/endpoints", json.dumps([ep]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if ep.startswith("tls/") and ca:
            conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(ca))
        s = zenoh.open(conf)  # a peer opens and keeps retrying in the background
        for k in ("**", "@ros2_lv/**"):
            s.declare_subscriber(k, lambda sample: sample.payload.to_bytes() not in own and received.append(1))
        sessions.append(s)
    emit("ready")
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        for s in sessions:
            for k, p in puts:
                s.put(k, p, attachment=bytes(33))
            for k in (cfg.grounding_node.command_key, cfg.sim.live.status_key, cfg.mapping_node.graph_key):
                replies.extend(r for r in s.get(k, payload=b"go to the fridge", timeout=0.2) if r.ok is not None)
            for k in ("**", "@ros2_lv/**"):  # '**' does not match rmw_zenoh's verbatim '@ros2_lv' chunk
                replies.extend(r for r in s.liveliness().get(k, timeout=0.2) if r.ok is not None)
    emit("intruder", received=len(received), replies=len(replies), sessions=len(sessions))
    for s in sessions:
        s.close()


def compressed_size(cdr: bytes) -> int | None:
    """Bytes of this sensor_msgs/Image as image_transport would send it: JPEG (quality 80) for colour,
    PNG of millimetres (16UC1) for 32FC1 depth in metres, PNG for 16UC1; None for other encodings."""
    import cv2
    import numpy as np

    from mapg_robot.msgs.typestore import deserialize

    m = deserialize(cdr, "sensor_msgs/msg/Image")
    data = np.asarray(m.data, dtype=np.uint8)
    if m.encoding in ("rgb8", "bgr8"):
        img = data.reshape(m.height, m.width, 3)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    elif m.encoding == "32FC1":
        depth = data.view(np.float32).reshape(m.height, m.width)
        mm = np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0, neginf=0.0).clip(0, 65535).astype(np.uint16)
        ok, buf = cv2.imencode(".png", mm)
    elif m.encoding in ("16UC1", "mono16"):
        ok, buf = cv2.imencode(".png", data.view(np.uint16).reshape(m.height, m.width))
    else:
        return None
    return len(buf) if ok else None


def meter(cfg, bus, topics: list[str] | None = None) -> None:
    """Every ROS topic of the domain, counted where this probe runs (the edge: what crosses the link when it
    subscribes to all): stdin "count SECONDS" -> {"ev": "meter", "seconds", "topics": {topic: [msgs/s, bytes/s,
    compressed bytes/s or null]}, "images": {topic: [width, height, encoding]}}; images are also compressed here
    as the robot would send them. With `topics`, only those (exact names; no compression estimate): a probe that
    adds no subscription the edge's nodes do not already hold (bench/deploy_edge.py)."""
    counts: dict[str, list] = {}
    images: dict[str, list] = {}
    lock = threading.Lock()
    wanted = None if topics is None else set(topics)

    def on(key, info) -> None:
        if wanted is not None and key.topic not in wanted:
            return
        small, shape = None, None
        if key.msgtype == "sensor_msgs/msg/Image":
            if wanted is None:
                small = compressed_size(info.cdr)
            from mapg_robot.msgs.typestore import deserialize

            m = deserialize(info.cdr, "sensor_msgs/msg/Image")
            shape = [int(m.width), int(m.height), str(m.encoding)]
        with lock:
            c = counts.setdefault(key.topic, [0, 0, None])
            c[0] += 1
            c[1] += len(info.cdr)
            if small is not None:
                c[2] = (c[2] or 0) + small
            if shape is not None:
                images[key.topic] = shape

    for pattern in (["**"] if topics is None else [f"{t.strip('/')}/**" for t in topics]):
        bus.subscribe_any(pattern, on)
    emit("ready")
    for line in sys.stdin:
        cmd, _, arg = line.strip().partition(" ")
        if cmd == "count":
            with lock:
                counts.clear()
                images.clear()
            t0 = time.monotonic()
            time.sleep(float(arg))
            dt = time.monotonic() - t0
            with lock:
                emit("meter", seconds=dt, topics={k: [v[0] / dt, v[1] / dt, None if v[2] is None else v[2] / dt]
                                                  for k, v in sorted(counts.items())}, images=dict(images))


def gaps(cfg, bus) -> None:
    """Where the follower's pose age comes from, seen at this host: the receipt times of the mapping node's
    map -> odom (robot.topics.tf), its pose (mapping_node.pose_topic) and /odom. stdin "gaps SECONDS" ->
    {"ev": "gaps", "streams": {name: {"n", "max_s", "p99_s", "long": [[t_before, gap_s], ...]}}} over the
    last SECONDS (receipt gaps longer than control.stale_after_s / 2 listed by when the gap began)."""
    from mapg_robot.msgs.typestore import deserialize

    seen: dict[str, list[float]] = {"map_odom": [], "pose": [], "odom": []}
    lock = threading.Lock()
    frames = (cfg.robot.frames.map, cfg.robot.frames.odom)

    def note(name: str) -> None:
        with lock:
            seen[name].append(time.monotonic())

    def on_tf(cdr: bytes, _info: Any) -> None:
        m = deserialize(cdr, "tf2_msgs/msg/TFMessage")
        if any((t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/")) == frames for t in m.transforms):
            note("map_odom")

    bus.subscribe_cdr(cfg.robot.topics.tf, "tf2_msgs/msg/TFMessage", on_tf)
    bus.subscribe_cdr(cfg.mapping_node.pose_topic, "geometry_msgs/msg/PoseStamped", lambda _c, _i: note("pose"))
    bus.subscribe_cdr(cfg.robot.topics.odom, "nav_msgs/msg/Odometry", lambda _c, _i: note("odom"))
    emit("ready")
    for line in sys.stdin:
        cmd, _, arg = line.strip().partition(" ")
        if cmd != "gaps":
            continue
        since, out = time.monotonic() - float(arg), {}
        with lock:
            for name, ts in seen.items():
                t = [x for x in ts if x >= since]
                g = sorted(b - a for a, b in zip(t, t[1:]))
                long = [[round(a, 3), round(b - a, 3)] for a, b in zip(t, t[1:]) if b - a > cfg.control.stale_after_s / 2]
                out[name] = {"n": len(t), "max_s": g[-1] if g else None,
                             "p99_s": g[int(0.99 * (len(g) - 1))] if g else None, "long": long}
        emit("gaps", streams=out)


ROLES = {"base": base, "localiser": localiser, "console": console, "meter": meter, "gaps": gaps}


def main(argv: list[str]) -> int:
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    if argv[:1] == ["intruder"]:  # intruder ENDPOINTS(comma) CA|- SECONDS: no bus, no credentials
        if len(argv) != 4:
            sys.stderr.write("usage: python -m mapg_robot.bench.deploy_probe intruder EP[,EP] CA|- SECONDS\n")
            return 2
        intruder(load_config(None), argv[1].split(","), None if argv[2] == "-" else argv[2], float(argv[3]))
        return 0
    if not (len(argv) in (1, 2) or (len(argv) == 3 and argv[0] == "meter")) or argv[0] not in ROLES:
        sys.stderr.write(f"usage: python -m mapg_robot.bench.deploy_probe {{{','.join(ROLES)}}} [CONFIG]"
                         " (meter CONFIG TOPIC[,TOPIC])\n")
        return 2
    cfg = load_config(argv[1] if len(argv) >= 2 else None)
    try:
        with Bus(cfg.bus) as bus:
            if len(argv) == 3:
                meter(cfg, bus, [t for t in argv[2].split(",") if t])
            else:
                ROLES[argv[0]](cfg, bus)
    except Exception as exc:  # one line for the harness reading our stdout
        emit("error", error=str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
