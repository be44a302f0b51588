"""An anchor box's geometry grids, kept across commands (the Spatial Agent's per-graph work, kernels.py).

A kernel's costly part is often geometry that no word of the command changes: the distance to a box's
footprint (`near`, "2 m from the fridge") and the distance beyond it along the ray from its center
("2.4 m behind the oven", surface convention) are functions of the box and of the cell's center alone;
the distance d0, σ and the frame only enter after (`kernels.metric`). Every command on the same graph
evaluates them again for the same boxes on windows that overlap (the 500-object latency scene: the same
three anchors and their six copies in 60 commands).

`FieldCache` keeps, per (geometry function, box, cell spacing), the grid on a lattice of cell centers
(sorted float32 x and y values) and answers a request on cells (X (1, W), Y (H, 1), float32) whose
centers are all in it with the stored values: a view when they are a contiguous block, gathered
otherwise. The lattice is the union of the centers requested so far (exact float32 values, nothing
assumed of their spacing or phase); a request with new centers grows it, evaluating the new rows and
columns only. The grids are element-wise functions of a cell's center made of exactly rounded
operations (sub, mul, abs, max, sqrt), so the values are bit for bit a fresh evaluation's
(tests/test_grounding_anchor_fields.py). The key is the box's content (id, center, size, yaw): a
moved, resized or turned box, or a part of it ("the foot of the bed"), is another key, so nothing
depends on a graph version being bumped. Grids are read-only (callers derive, never edit).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

#: Fields kept: at most MAX_FIELDS, each at most MAX_CELLS float32 cells (4 MB), all together at most
#: MAX_TOTAL_CELLS (32 MB); the least recently used is dropped first.
MAX_FIELDS = 256
MAX_CELLS = 1_000_000
MAX_TOTAL_CELLS = 8_000_000


def _spacing(v: np.ndarray) -> tuple[float, int] | None | bool:
    """A lattice's cell spacing and phase (in 16ths of a cell): lattices of one spacing but another
    phase (the focus's coarse cells start at any fine cell) are kept apart, each one a plain grid.
    None for a single center; False when the first two are not increasing finite values (not a lattice)."""
    if v.size < 2:
        return None
    x0, x1 = v[:2].tolist()  # Python floats: numpy scalars' arithmetic costs a microsecond an operation
    step = x1 - x0
    if not (step > 0 and step < float("inf")):
        return False
    return round(step, 4), int(round((x0 / step) % 1.0 * 16)) % 16


def _index(lattice: np.ndarray, want: np.ndarray) -> np.ndarray | slice | None:
    """Where the lattice holds the wanted centers (exactly, in their order): a slice when they are a
    block of it, indices otherwise; None when one is missing. (Compared as bytes: np.array_equal costs
    ≈ 5 x as much on these few hundred values, and the lookup runs for every anchor candidate.)"""
    a = int(lattice.searchsorted(want[0]))
    b = a + want.size
    if b <= lattice.size and lattice[a:b].tobytes() == want.tobytes():
        return slice(a, b)
    idx = lattice.searchsorted(want)
    if int(idx.max()) >= lattice.size or lattice[idx].tobytes() != want.tobytes():
        return None
    return idx


class FieldCache:
    """Geometry grids by (function name, box content, cell spacing) on growing lattices (see the module)."""

    def __init__(self, size: int = MAX_FIELDS, max_cells: int = MAX_CELLS, max_total: int = MAX_TOTAL_CELLS) -> None:
        self.size, self.max_cells, self.max_total = size, max_cells, max_total
        self.cells = 0  # float32 cells held
        self._fields: OrderedDict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self._lock = threading.Lock()  # a node may ground from more than one thread
        self.hits = self.misses = 0

    def clear(self) -> None:
        with self._lock:
            self._fields.clear()
            self.cells = 0

    def grid(self, name: str, a, x: np.ndarray, y: np.ndarray,
             fn: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        """fn(x, y) for box `a` (an AnchorGeom object box) on the cells (x (1, W), y (H, 1), float32),
        from the kept grid where it holds them; anything else (points, rooms, float64) is fn(x, y)."""
        if not (a.kind == "object" and isinstance(x, np.ndarray) and isinstance(y, np.ndarray)
                and x.dtype == np.float32 and y.dtype == np.float32 and x.ndim == 2 and y.ndim == 2
                and x.shape[0] == 1 and y.shape[1] == 1 and x.size and y.size):
            return fn(x, y)
        xs, ys = x.ravel(), y.ravel()
        sx, sy = _spacing(xs), _spacing(ys)
        if sx is False or sy is False or (sx is None and not np.isfinite(xs[0])) or \
                (sy is None and not np.isfinite(ys[0])):
            return fn(x, y)  # not a lattice of finite, increasing centers
        if xs.size * ys.size > self.max_cells:
            return fn(x, y)  # a window larger than any field may be: computed, not kept
        key = (name, a.id, a.center.tobytes(), a.size.tobytes(), a.yaw, sx, sy)
        with self._lock:
            hit = self._fields.get(key)
            if hit is not None:
                self._fields.move_to_end(key)
        if hit is not None:
            got = _take(hit, xs, ys)
            if got is not None:
                self.hits += 1
                return got
        self.misses += 1
        field = _grow(hit, xs, ys, fn, self.max_cells)
        with self._lock:
            old = self._fields.pop(key, None)
            self.cells += field[2].size - (0 if old is None else old[2].size)
            self._fields[key] = field
            while len(self._fields) > self.size or (self.cells > self.max_total and len(self._fields) > 1):
                self.cells -= self._fields.popitem(last=False)[1][2].size
        return _take(field, xs, ys)


def _take(field: tuple[np.ndarray, np.ndarray, np.ndarray], xs: np.ndarray, ys: np.ndarray) -> np.ndarray | None:
    """The field's values on the cells (xs, ys), a view when they are a block of it; None if it lacks one."""
    lx, ly, g = field
    cols, rows = _index(lx, xs), _index(ly, ys)
    if cols is None or rows is None:
        return None
    if isinstance(cols, slice) and isinstance(rows, slice):
        return g[rows, cols]
    return g[np.ix_(np.arange(ly.size)[rows], np.arange(lx.size)[cols])]


def _grow(field: tuple | None, xs: np.ndarray, ys: np.ndarray, fn: Callable, max_cells: int) -> tuple:
    """A field on the union of its lattice and the centers (xs, ys): the kept values where it has them,
    fn on the new rows (whole width) and on the new columns of the old rows; a new field (xs, ys) when
    there is none or the union would exceed max_cells."""
    if field is not None:
        lx, ly, g = field
        ux, uy = np.union1d(lx, xs), np.union1d(ly, ys)
        if ux.size * uy.size > max_cells:
            field = None
    if field is None:
        g = np.ascontiguousarray(fn(xs[None, :].copy(), ys[:, None].copy()), dtype=np.float32)
        g.setflags(write=False)
        return xs.copy(), ys.copy(), g
    oc, orr = np.searchsorted(ux, lx), np.searchsorted(uy, ly)  # the old lattice's places in the union
    nc, nr = np.setdiff1d(np.arange(ux.size), oc), np.setdiff1d(np.arange(uy.size), orr)
    out = np.empty((uy.size, ux.size), np.float32)
    out[np.ix_(orr, oc)] = g
    if nr.size:
        out[nr, :] = fn(ux[None, :], uy[nr][:, None])
    if nc.size:
        out[np.ix_(orr, nc)] = fn(ux[nc][None, :], ly[:, None])
    out.setflags(write=False)
    return ux, uy, out


#: The process's cache (kernels.py); content-keyed, so one for every graph and Grounder.
FIELDS = FieldCache()
