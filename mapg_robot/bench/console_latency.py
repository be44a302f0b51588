"""Enter -> path drawn in the web console: the operator's latency, measured in a real browser.

A closed loop on the simulated apartment (`ClosedLoop`, fixed GT map: grounding, planner, control in
its own process, `mapg sim --live` in a subprocess), `mapg console --web` in a subprocess joined to the
nodes' bus, and Debian's headless Chromium driven by Playwright. Each command is typed into the page
and Enter pressed; the page itself stamps `performance.now()` at Enter, at the grounding result and
at the first path it draws (`window.mapgMetrics`), so the numbers are what an operator sees, browser
rendering included. After each path the console's STOP (Escape) holds the robot near where it was.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

from mapg_robot.errors import MapgError

CHROMIUM = Path("/usr/bin/chromium")
DONE = ("window.mapgMetrics.length > 0 && (window.mapgMetrics.at(-1).pathMs !== null || "
        "['error', 'clarification', 'idle'].includes(document.getElementById('status').dataset.status))")
STOPPED = "['stopped', 'error', 'idle'].includes(document.getElementById('status').dataset.status)"


def _poll(page, expr: str, timeout_s: float, what: str) -> Any:
    """`page.evaluate(expr)` until truthy (the console's CSP refuses Playwright's wait_for_function)."""
    from playwright.sync_api import Error

    deadline = time.monotonic() + timeout_s
    while True:
        try:
            got = page.evaluate(expr)
            if got:
                return got
        except Error:
            pass
        if time.monotonic() >= deadline:
            raise MapgError(f"the console page did not show {what} within {timeout_s:g} s")
        time.sleep(0.02)


def default_commands(scene_graph: dict[str, Any], n: int) -> list[str]:
    """`n` commands over the objects the map holds once (no 'which one?' question): alternating
    'go to the X' and 'go one meter in front of the X'."""
    labels = [o["label"] for o in scene_graph.get("objects", [])]
    unique = [lab for lab in dict.fromkeys(labels) if labels.count(lab) == 1]
    if not unique:
        raise MapgError("the simulated map holds no object that appears only once to command")
    forms = ("go to the {}", "go one meter in front of the {}")
    return [forms[i % 2].format(unique[(i // 2) % len(unique)]) for i in range(n)]


def measure(cfg, n_commands: int = 20, seed: int = 7, headed: bool = False,
            on_command: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Type `n_commands` commands (`cfg` = AppConfig; its bus becomes loopback); the per-command rows and p50/p95 of Enter -> result and -> path (ms)."""
    if n_commands < 1:
        raise MapgError(f"--commands must be at least 1 (got {n_commands})")
    if not CHROMIUM.exists():
        raise MapgError("the console benchmark needs Debian's chromium (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise MapgError("the console benchmark needs playwright (pip install -e '.[test]')") from None
    from mapg_robot.bench.closed_loop import ClosedLoop, _free_port
    from mapg_robot.bench.sim_handle import MapgProcess
    from mapg_robot.bench.stats import percentile
    rows: list[dict[str, Any]] = []
    with ClosedLoop(cfg, seed=seed, localisation="gt") as loop:
        commands = default_commands(loop.sim.scene_graph(), n_commands)
        console_bus = loop.cfg.bus.model_copy(update=dict(listen=[], connect=list(loop.cfg.bus.listen),
                                                          node_name="console"))
        port = _free_port()
        # the console listens where the nodes publish (on the GT map the pose is the simulator's)
        web = MapgProcess(["console", "--web", "--port", str(port)], console_bus,
                          env={"MAPG_MAPPING_NODE__POSE_TOPIC": loop.cfg.mapping_node.pose_topic})
        try:
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=not headed)
                page = browser.new_page(viewport={"width": 1300, "height": 850})
                deadline = time.monotonic() + 60.0
                while True:
                    web.check_alive()
                    try:
                        page.goto(f"http://127.0.0.1:{port}/")
                        break
                    except Exception:  # noqa: BLE001 - the server is not listening yet
                        if time.monotonic() > deadline:
                            raise MapgError("the web console did not serve its page within 60 s") from None
                        time.sleep(0.2)
                _poll(page, "window.mapgEvents.includes('hello') && S.graph && S.pose !== null", 60,
                      "the map and the robot's pose")
                for text in commands:
                    page.fill("#command", text)
                    page.press("#command", "Enter")
                    _poll(page, DONE, 30, f"a path or an answer for '{text}'")
                    m = page.evaluate("window.mapgMetrics.at(-1)")
                    row = {"command": text, "status": page.evaluate("document.getElementById('status').dataset"
                                                                    ".status"),
                           "result_ms": m["resultMs"], "path_ms": m["pathMs"]}
                    rows.append(row)
                    if on_command:
                        on_command(row)
                    page.keyboard.press("Escape")
                    _poll(page, STOPPED, 10, "the robot stopped")
                browser.close()
        finally:
            web.close()
    paths = [r["path_ms"] for r in rows if r["path_ms"] is not None]
    results = [r["result_ms"] for r in rows if r["result_ms"] is not None]
    return {"commands": len(rows), "paths": len(paths),
            "path_ms": {"p50": percentile(paths, 50, 1), "p95": percentile(paths, 95, 1),
                        "max": round(max(paths), 1) if paths else None},
            "result_ms": {"p50": percentile(results, 50, 1), "p95": percentile(results, 95, 1)}, "rows": rows}
