"""`mapg bus ...`: a site's bus credentials and the Zenoh config a router (rmw_zenohd) gets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.common import ConfigOpt, RobotOpt, console, load

app = typer.Typer(help="Bus security: certificates, passwords and the Zenoh config of a site.", no_args_is_help=True)


@app.command("gen-certs")
def gen_certs(
    directory: Annotated[Path, typer.Argument(help="Folder to write the site's CA, certificates and passwords to.",
                                              show_default=False)],
    role: Annotated[Optional[list[str]], typer.Option(
        "--role", help="A role to issue a certificate for (its common name); repeat it. "
                       "Default: robot, control, node, console.")] = None,
    host: Annotated[Optional[list[str]], typer.Option(
        "--host", help="A host name or IP address the certificates name (subjectAltName) besides localhost, "
                       "127.0.0.1 and ::1: the robot's, for verify_name_on_connect; repeat it.")] = None,
    days: Annotated[float, typer.Option("--days", min=1, max=3650, help="Validity of the role certificates.")] = 825,
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace a site already in DIRECTORY.")] = False,
) -> None:
    """Make a CA and, per role, a certificate + key, a password file and the router's credentials file.

    Writes ca.pem / ca.key (keep ca.key off the robot), ROLE.pem / ROLE.key, ROLE.password and
    usrpwd.txt (ROLE:password lines for bus.security.auth.dictionary_file). Keys and passwords are
    mode 0600. Copy to each machine only its own role's files and ca.pem.

    Examples:

      mapg bus gen-certs site --host ai-worker.local --host 192.168.1.10

      mapg bus gen-certs site --role robot --role control --role console --role teleop
    """
    from mapg_robot.bus.certs import DEFAULT_ROLES, generate_site

    files = generate_site(directory, role or list(DEFAULT_ROLES), host or [], days, overwrite)
    console.print(f"CA: {files.ca_certificate} (its key {files.directory / 'ca.key'}: keep it off the robot)",
                  highlight=False, markup=False)
    for r, (cert, key) in files.certificates.items():
        console.print(f"{r}: {cert}, {key}, {files.password_files[r]}", highlight=False, markup=False)
    console.print(f"router credentials (bus.security.auth.dictionary_file): {files.dictionary_file}",
                  highlight=False, markup=False)
    console.print("next: set bus.security in each machine's config (see configs/secure_site.yaml)",
                  highlight=False, markup=False)


@app.command("zenoh-config")
def zenoh_config_cmd(
    config: ConfigOpt = None,
    robot: RobotOpt = None,
    out: Annotated[Optional[Path], typer.Option(
        "--out", "-o", help="Write the JSON5 there (mode 0600, with the password when bus.security.auth has one) "
                            "instead of printing it with the password masked.")] = None,
) -> None:
    """The Zenoh session config this bus opens with (mode, endpoints, TLS, auth, access control), as JSON5.

    Give it to rmw_zenohd (ZENOH_ROUTER_CONFIG_URI=FILE) or to the robot's ROS nodes
    (ZENOH_SESSION_CONFIG_URI=FILE) so they enforce the same rules; Zenoh fills in what it omits.
    It carries the lease every session of the bus announces (bus.lease_ms, 2 s: a client cut off by an
    outage is given up and let back in as fast as a router); with bus.mode router also the link timing
    `mapg bus router` uses (the connect retry, the block close): rmw_zenohd then gives up a dead Wi-Fi link
    to the edge's router as soon. Its receive threads are not a config key: start rmw_zenohd with
    ZENOH_RUNTIME='(rx: (worker_threads: 8))' in its environment, as `mapg bus router` runs.

    Examples:

      MAPG_BUS__MODE=router MAPG_BUS__LISTEN='["tls/[::]:7447"]' mapg bus zenoh-config -c configs/secure_site.yaml -o router.json5
    """
    import json

    from mapg_robot.bus.certs import write_private
    from mapg_robot.bus.zconfig import settings_document, zenoh_settings
    from mapg_robot.errors import MapgError

    from mapg_robot.bus.router import LinkTiming

    bus = load(config, robot).bus
    settings = zenoh_settings(bus, secrets=out is not None)
    if bus.mode == "router":
        settings += LinkTiming.for_bus(bus).settings()
    text = json.dumps(settings_document(settings), indent=2) + "\n"
    if out is None:
        console.print(text, end="", highlight=False, markup=False, soft_wrap=True)
        return
    try:
        write_private(out, text.encode())
    except OSError as exc:
        raise MapgError(f"could not write {out}: {exc.strerror or exc}") from None
    console.print(f"wrote {out}", highlight=False, markup=False)


@app.command("router")
def router_cmd(
    config: ConfigOpt = None,
    listen: Annotated[Optional[list[str]], typer.Option(
        "--listen", "-l", help="Endpoint to listen on, e.g. tcp/0.0.0.0:7447 or tls/[::]:7447; repeat it "
                               "(default: bus.listen).")] = None,
    connect: Annotated[Optional[list[str]], typer.Option(
        "--connect", "-e", help="Another router to connect to (router to router); repeat it (default: bus.connect).")] = None,
    duration: Annotated[float, typer.Option("--duration", "-d", help="Stop after this many seconds (0 = until "
                                            "Ctrl-C / SIGTERM).")] = 0.0,
    lease_ms: Annotated[Optional[int], typer.Option("--lease-ms", help="The lease this router announces (ms): "
                        "a link silent that long is closed by the other side (default bus.lease_ms, 2000; Zenoh's own "
                        "10000).")] = None,
    keep_alive: Annotated[Optional[int], typer.Option("--keep-alive", help="Keep-alives sent per lease (default "
                          "bus.keep_alive, 4).")] = None,
    retry_init_ms: Annotated[Optional[int], typer.Option("--retry-init-ms", help="First wait (ms) before connecting "
                             "again to a --connect router whose transport closed (default 1000).")] = None,
    retry_max_ms: Annotated[Optional[int], typer.Option("--retry-max-ms", help="Longest wait (ms) between those "
                            "attempts (default 4000).")] = None,
    retry_factor: Annotated[Optional[float], typer.Option("--retry-factor", help="Each failed attempt multiplies "
                            "the wait by this (default 2).")] = None,
    block_close_ms: Annotated[Optional[int], typer.Option("--block-close-ms", help="A sample that must not be "
                              "dropped waiting this long (ms) for room in a router's queue to another closes that "
                              "transport (default 1000; Zenoh's own 5000).")] = None,
    rx_threads: Annotated[Optional[int], typer.Option("--rx-threads", help="Zenoh receive threads of this router "
                          "(default 8; Zenoh's own 2; ZENOH_RUNTIME, when set, wins): closing a session that died "
                          "in an outage holds one for seconds.")] = None,
) -> None:
    """Run a Zenoh router (what rmw_zenohd / zenohd is on the robot) with bus.security applied.

    Every other process of the site connects to it as a client (configs/deploy/*.yaml). Under
    bus.security.profile: secure it speaks TLS only, requires a certificate of the site's CA and
    enforces the role ACL. Each router it connects to or loses is one line (UTC "2026-01-31T12:00:00.123Z
    router ZID connected" / "... lost"): an outage of the link to the edge and the reconnection after it.
    Ctrl-C / SIGTERM stop it (exit 0, also when the link to the other routers is gone and its goodbye
    cannot reach them: it says so). RUST_LOG=zenoh=info shows Zenoh's own log, as for zenohd.
    The lease it announces is 2 s (Zenoh's own is 10 s): a router silent that long is given up and the one
    that connected to it connects again, so after a Wi-Fi outage of seconds data crosses again a few hundred
    ms after the link is back, instead of waiting for TCP's backed-off retransmission (seconds). Give both
    routers the same --lease-ms / --keep-alive; --retry-* set how often a closed --connect is tried again.
    A sample that must not be dropped waiting 1 s (--block-close-ms; Zenoh's 5 s) for room in the queue to
    another router closes that transport: with 5 s the robot's router held a dead link open past its lease.
    It runs 8 Zenoh receive threads (--rx-threads; Zenoh's 2): closing a session that died in an outage
    holds one in close() for seconds, and with the edge's router and a console dropping together the
    router read nothing from anyone for 3 s after the link was back. On the robot and the edge also set
    sysctl net.ipv4.tcp_retries2=3 (the kernel's 15 keeps a dead connection ~15 min): closing a TLS link
    whose send buffer an outage filled otherwise waits for TCP after the link is back, and the other router's
    reconnection joins that stale transport and is closed with it (bus/router.py LinkTiming).

    Examples:

      mapg bus router -c configs/deploy/robot.yaml

      mapg bus router -c configs/deploy/robot.yaml --listen tcp/0.0.0.0:7447

      MAPG_BUS__SECURITY__PROFILE=secure mapg bus router -c configs/secure_site.yaml --listen tls/[::]:7447

      mapg bus router --listen tcp/0.0.0.0:7447 --lease-ms 10000    # Zenoh's own lease (zenohd, rmw_zenohd)
    """
    import signal
    import threading
    import time

    from mapg_robot.bus.router import LinkTiming, Router, apply_runtime
    from mapg_robot.errors import MapgError

    if duration < 0:
        raise MapgError(f"--duration must be zero or positive (got {duration})")
    given = {"lease_ms": lease_ms, "keep_alive": keep_alive, "retry_init_ms": retry_init_ms,
             "retry_max_ms": retry_max_ms, "retry_factor": retry_factor, "block_close_ms": block_close_ms,
             "rx_threads": rx_threads}
    bus = load(config).bus
    timing = LinkTiming.for_bus(bus, **given)
    apply_runtime(timing)  # before this process's first Zenoh session
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        def on_router(link) -> None:  # the link to another router (the edge's, the robot's) up or down
            at = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(link.t)) + f".{int(link.t * 1e3) % 1000:03d}Z"
            console.print(f"{at} router {link.zid} {'connected' if link.up else 'lost'}", highlight=False,
                          markup=False, soft_wrap=True)

        with Router(bus, listen or None, connect, on_router=on_router, timing=timing) as r:
            sec = bus.security.profile
            console.print(f"router {r.zid} listening on {', '.join(r.listen)}"
                          + (f", connecting to {', '.join(r.connect)}" if r.connect else "")
                          + f" (domain {bus.domain_id}, security {sec})", highlight=False, markup=False)
            end = time.monotonic() + duration if duration > 0 else float("inf")
            while not stop.wait(0.2) and time.monotonic() < end:
                pass
            n = len(r.transports())
        note = f"; {r.close_note}" if r.close_note else ""
        console.print(f"router stopped ({n} session(s) were connected){note}", highlight=False, markup=False,
                      soft_wrap=True)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
