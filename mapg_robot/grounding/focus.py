"""Coarse-to-fine windows of a goal density (the Spatial Agent's focus, density.py).

Large windows (many anchor candidates spread over the flat) are first composed on FOCUS_FACTOR x
coarser cells; only the part near the composed maximum is evaluated at full resolution, each
candidate keeping the normaliser of its whole kernel (`focus_window`), and candidates whose kernels miss
that part are dropped (`cull`).
"""

from __future__ import annotations

import math

import numpy as np

from mapg_robot.grounding.component_memo import ComponentMemo
from mapg_robot.grounding.kernels import KernelSpec

#: Coarse-to-fine (focus_window): windows larger than this many cells are first composed on
#: FOCUS_FACTOR x coarser cells; only the part within FOCUS_DROP_NATS of the maximum (+ FOCUS_PAD_M) is
#: evaluated at full resolution.
FOCUS_MIN_CELLS = 40000
FOCUS_FACTOR = 4
FOCUS_DROP_NATS = 20.0
FOCUS_PAD_M = 1.0


def focus_window(agent, specs: list[list[KernelSpec]], gx0: float, gy0: float, w: int, h: int, old: tuple | None = None,
                 keys: dict | None = None, memo: ComponentMemo | None = None
                 ) -> tuple[float, float, int, int, int, list[list[float]], tuple]:
    """Coarse-to-fine: compose the clauses on FOCUS_FACTOR-times coarser cells and keep the part of
    the window within FOCUS_DROP_NATS of the composed maximum, plus FOCUS_PAD_M (the rest holds
    < e^-FOCUS_DROP_NATS of the peak's density). With several anchor candidates per clause the
    union of their kernels spans the flat, their product a few metres. Returns the new window, the
    cell count it replaced and each candidate's offset log B(o) - log Z_o with Z_o summed over the
    whole coarse window (in fine cells), so a kernel the new window cuts is not re-normalised in it.
    `old`: an earlier density's coarse record (X, Y, cell, [(content keys, log, offsets)] per clause); a
    clause whose specs have the same content (`keys`: id(spec) -> content key) on the same cells takes its
    log. Returns this one's record last."""
    res, f = agent.cfg.resolution, FOCUS_FACTOR
    rc, wc, hc = res * f, int(math.ceil(w / f)), int(math.ceil(h / f))
    X = (gx0 + (np.arange(wc) + 0.5) * rc)[None, :].astype(np.float32)
    Y = (gy0 + (np.arange(hc) + 0.5) * rc)[:, None].astype(np.float32)
    same = old is not None and old[2] == rc and np.array_equal(old[0], X) and np.array_equal(old[1], Y)
    keys = keys if keys is not None else {id(sp): sp.content_key() for ss in specs for sp in ss}
    mine = [[keys[id(sp)] for sp in ss] for ss in specs]
    hit = {ci: old[3][ci][1:] for ci in range(len(specs)) if same and ci < len(old[3]) and old[3][ci][0] == mine[ci]}
    todo = [ci for ci in range(len(specs)) if ci not in hit]
    logs_t, _, norms_t, _, _ = agent._clause_logs([specs[ci] for ci in todo], X, Y, rc, (hc, wc), False,
                                                 memo=memo)
    hit.update(zip(todo, zip(logs_t, norms_t)))
    logs, norms = [hit[ci][0] for ci in range(len(specs))], [hit[ci][1] for ci in range(len(specs))]
    record = (X, Y, rc, [(ks, lg, nm) for ks, lg, nm in zip(mine, logs, norms)])
    offsets = [[o - 2.0 * math.log(f) if len(ss) > 1 else 0.0 for o in nm] for ss, nm in zip(specs, norms)]
    comp = logs[0].copy()
    for cl in logs[1:]:
        comp += cl
    m = float(np.max(comp))
    if not math.isfinite(m):
        return gx0, gy0, w, h, h * w, offsets, record
    rr, cc = np.nonzero(comp >= m - FOCUS_DROP_NATS)
    x0 = max(gx0, gx0 + cc.min() * rc - FOCUS_PAD_M)
    x1 = min(gx0 + w * res, gx0 + (cc.max() + 1) * rc + FOCUS_PAD_M)
    y0 = max(gy0, gy0 + rr.min() * rc - FOCUS_PAD_M)
    y1 = min(gy0 + h * res, gy0 + (rr.max() + 1) * rc + FOCUS_PAD_M)
    nx0 = gx0 + math.floor((x0 - gx0) / res + 1e-9) * res
    ny0 = gy0 + math.floor((y0 - gy0) / res + 1e-9) * res
    nw = max(1, int(math.ceil((x1 - nx0) / res - 1e-9)))
    nh = max(1, int(math.ceil((y1 - ny0) / res - 1e-9)))
    return nx0, ny0, nw, nh, h * w, offsets, record


def cull(specs: list[list[KernelSpec]], offsets: list[list[float]], window: tuple[float, float, float, float]
          ) -> tuple[list[list[KernelSpec]], list[list[float]], list[list[str]]]:
    """Drop the anchor candidates whose kernel support misses the (focused) window: their density
    there is below e^-8 of their own peak. Each clause keeps at least its most likely candidate."""
    x0, x1, y0, y1 = window
    out_s, out_o, culled = [], [], []
    for ss, oo in zip(specs, offsets):
        keep = [k for k, s in enumerate(ss) if s.support is None or not (
            s.support[1] < x0 or s.support[0] > x1 or s.support[3] < y0 or s.support[2] > y1)]
        keep = keep or [max(range(len(ss)), key=lambda k: ss[k].weight)]
        out_s.append([ss[k] for k in keep])
        out_o.append([oo[k] for k in keep] if len(keep) > 1 else [0.0])
        culled.append([ss[k].anchor.id for k in range(len(ss)) if k not in keep])
    return out_s, out_o, culled
