"""Room outlines: the polygon of a region mask (skimage find_contours + Douglas-Peucker) in `map` metres."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from mapg_robot.scenegraph.geometry import polygon_area


def region_polygon(mask: np.ndarray, resolution: float, origin_xy: tuple[float, float],
                   tolerance_m: float) -> np.ndarray | None:
    """(K, 2) counter-clockwise outline in `map` of the largest part of a region mask, or None."""
    from skimage.measure import find_contours

    filled = ndimage.binary_fill_holes(mask)
    contours = find_contours(np.pad(filled.astype(float), 1), 0.5)
    if not contours:
        return None
    c = max(contours, key=len)
    c = _approximate_polygon(c, tolerance=tolerance_m / resolution) if tolerance_m > 0 else c
    if len(c) > 3 and np.allclose(c[0], c[-1]):
        c = c[:-1]
    xy = np.column_stack([origin_xy[0] + (c[:, 1] - 0.5) * resolution, origin_xy[1] + (c[:, 0] - 0.5) * resolution])
    if len(xy) < 3 or abs(polygon_area(xy)) <= resolution ** 2:
        return None
    return xy if polygon_area(xy) > 0 else xy[::-1]


def _approximate_polygon(coords: np.ndarray, tolerance: float) -> np.ndarray:
    """skimage.measure.approximate_polygon (Douglas-Peucker), the same arithmetic step for step.

    Copied from scikit-image 0.26 (BSD-3-Clause, (c) the scikit-image team) because importing it
    imports scipy.signal, half a second that `mapg map` spent on this one function."""
    if tolerance <= 0:
        return coords
    chain = np.zeros(coords.shape[0], "bool")
    dists = np.zeros(coords.shape[0])  # distances of all points, filled per segment
    chain[0] = True
    chain[-1] = True
    pos_stack = [(0, chain.shape[0] - 1)]
    end_of_chain = False
    while not end_of_chain:
        start, end = pos_stack.pop()
        r0, c0 = coords[start, :]
        r1, c1 = coords[end, :]
        dr = r1 - r0
        dc = c1 - c0
        segment_angle = -np.arctan2(dr, dc)
        segment_dist = c0 * np.sin(segment_angle) + r0 * np.cos(segment_angle)
        segment_coords = coords[start + 1: end, :]
        segment_dists = dists[start + 1: end]
        # perpendicular distance where the point projects inside the segment, else to the nearer end
        dr0 = segment_coords[:, 0] - r0
        dc0 = segment_coords[:, 1] - c0
        dr1 = segment_coords[:, 0] - r1
        dc1 = segment_coords[:, 1] - c1
        projected_lengths0 = dr0 * dr + dc0 * dc
        projected_lengths1 = -dr1 * dr - dc1 * dc
        perp = np.logical_and(projected_lengths0 > 0, projected_lengths1 > 0)
        eucl = np.logical_not(perp)
        segment_dists[perp] = np.abs(segment_coords[perp, 0] * np.cos(segment_angle)
                                     + segment_coords[perp, 1] * np.sin(segment_angle) - segment_dist)
        segment_dists[eucl] = np.minimum(np.sqrt(dc0[eucl] ** 2 + dr0[eucl] ** 2),
                                         np.sqrt(dc1[eucl] ** 2 + dr1[eucl] ** 2))
        if np.any(segment_dists > tolerance):
            new_end = start + np.argmax(segment_dists) + 1  # the point farthest from the segment
            pos_stack.append((new_end, end))
            pos_stack.append((start, new_end))
            chain[new_end] = True
        if len(pos_stack) == 0:
            end_of_chain = True
    return coords[chain, :]
