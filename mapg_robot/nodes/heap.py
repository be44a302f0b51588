"""The runtime's long-lived heap kept out of the cyclic garbage collector's full collections.

A full (generation-2) collection walks every tracked object and holds the GIL throughout: in the
runtime process (mapping, grounding and planner nodes, ~185,000 objects once the first map is in:
imported modules, the typestore, the map) it took 130-230 ms on a 2-core box, and whichever node
was working then waited, e.g. a command between its grounding and its trajectory (`mapg bench
motion`'s latency tail) or an in-process control loop ("missed deadline: 325 ms between ticks").
`gc.freeze()` moves the objects alive now to a permanent generation the collector no longer
visits; what is allocated later is collected as before, and objects freed by reference counting
are freed as before. Only cyclic garbage among frozen objects waits for `release`, which puts
them back (`gc.unfreeze`) once the last holder is done, so a process that starts and closes many
runtimes (the tests) keeps nothing. The control child process freezes its own heap
(nodes/control_process.freeze_heap).
"""

from __future__ import annotations

import gc
import threading

_lock = threading.Lock()
_holders = 0


def freeze() -> int:
    """Collect, then freeze every object alive now; each call is a holder that calls `release` once.
    Returns the number of objects frozen in all."""
    global _holders
    with _lock:
        gc.collect()
        gc.freeze()
        _holders += 1
        return gc.get_freeze_count()


def release() -> None:
    """One holder of `freeze` is done; the last one puts the frozen objects back under the collector."""
    global _holders
    with _lock:
        if _holders == 0:
            return
        _holders -= 1
        if _holders == 0:
            gc.unfreeze()


def holders() -> int:
    """Calls of `freeze` not yet released."""
    return _holders
