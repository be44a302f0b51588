"""Named random streams: one numpy Generator per (seed, purpose), never the global RNG.

Separate streams keep, for example, the lidar noise unchanged when the camera settings
change, and a shorter run a prefix of a longer one.
"""

from __future__ import annotations

import numpy as np

STREAM_WORLD = 1
STREAM_ODOM = 2
STREAM_LIDAR_2D = 3
STREAM_CAMERA = 4
STREAM_DETECTOR = 5
STREAM_LIDAR_3D = 6


def stream(seed: int, purpose: int, sub: int = 0) -> np.random.Generator:
    """The Generator for `purpose` (a STREAM_* constant) of run `seed`; `sub` splits it further."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), int(purpose), int(sub)])))
