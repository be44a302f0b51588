"""Waiting on the console page in Chromium under its Content-Security-Policy.

Playwright's `page.wait_for_function` evaluates its expression with the page's `eval`, which the
console's CSP (script-src 'self', no 'unsafe-eval') refuses; `page.evaluate` goes through the
DevTools protocol and is not refused. `wait_js` polls it against a deadline instead.
"""

from __future__ import annotations

import time


def wait_js(page, expr: str, timeout_s: float, what: str | None = None, step_s: float = 0.05):
    """Poll `expr` in `page` until it is truthy (returns it); AssertionError after `timeout_s`.

    An evaluation that fails (the page navigating, `S.result` still null) counts as not yet."""
    from playwright.sync_api import Error

    deadline, last = time.monotonic() + timeout_s, ""
    while True:
        try:
            got = page.evaluate(expr)
            if got:
                return got
        except Error as exc:
            last = f" (last: {str(exc).splitlines()[0]})"
        if time.monotonic() >= deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what or expr}{last}")
        time.sleep(step_s)
