"""Read 8-bit PGM images (binary P5 or ASCII P2), as Nav2 map_server writes and reads them."""

from __future__ import annotations

import numpy as np

from mapg_robot.errors import MapgError


class PgmError(MapgError):
    """A file that is not a readable 8-bit PGM."""


def read_pgm(data: bytes, what: str = "the image") -> np.ndarray:
    """(H, W) uint8 in image order (first row = top = highest y of a map), scaled to 0..255."""
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:  # magic, width, height, maxval (comments start with '#')
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.find(b"\n", pos) + 1 or len(data)
            continue
        end = pos
        while end < len(data) and not data[end:end + 1].isspace():
            end += 1
        if end == pos:
            raise PgmError(f"{what} is not a PGM file (its header is incomplete)")
        tokens.append(data[pos:end])
        pos = end
    try:
        magic, (w, h, maxval) = tokens[0], (int(t) for t in tokens[1:])
    except ValueError:
        raise PgmError(f"{what} is not a PGM file (its size is not a number)") from None
    if magic == b"P5":
        if maxval > 255:
            raise PgmError(f"{what} has 16-bit pixels, which this reader does not support")
        raw = np.frombuffer(data[pos + 1:pos + 1 + w * h], dtype=np.uint8)
    elif magic == b"P2":
        raw = np.array(data[pos:].split()[:w * h], dtype=np.int64)
    else:
        raise PgmError(f"{what} is not a PGM file (magic {magic[:2]!r})")
    if raw.size != w * h:
        raise PgmError(f"{what} is truncated ({raw.size} of {w * h} pixels)")
    if maxval <= 0:
        raise PgmError(f"{what} is not a PGM file (maxval {maxval})")
    return (raw.reshape(h, w).astype(np.float64) * (255.0 / maxval)).round().astype(np.uint8)
