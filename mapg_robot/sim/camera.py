"""Simulated RGB-D head camera: pinhole rays in the REP-103 optical frame (z forward, x right, y down).

Depth is z-depth along the optical axis (what depth_registered images hold), not ray
length: rays are built with a unit z component, so the ray parameter of a hit is the
z-depth. Colour is the surface colour with Lambertian shading (a fixed ceiling light
plus a headlight); depth noise grows with the square of the depth, like stereo.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mapg_robot.sim.scene import Scene

_SUN = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def from_hfov(width: int, height: int, hfov_deg: float) -> "Intrinsics":
        """Square pixels; the principal point at the image center ((W-1)/2, (H-1)/2)."""
        fx = 0.5 * width / np.tan(np.radians(hfov_deg) / 2)
        return Intrinsics(width, height, float(fx), float(fx), (width - 1) / 2, (height - 1) / 2)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@lru_cache(maxsize=8)
def pixel_rays(intr: Intrinsics) -> np.ndarray:
    """(H, W, 3) ray directions in the optical frame with z = 1 (pixel centers)."""
    u, v = np.meshgrid(np.arange(intr.width, dtype=float), np.arange(intr.height, dtype=float))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=2)
    rays.setflags(write=False)
    return rays


@lru_cache(maxsize=8)
def _unit_rays32(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """float32 (H, W, 3) rays and their unit versions (rendering works in float32)."""
    r = pixel_rays(intr).astype(np.float32)
    return r, r / np.linalg.norm(r, axis=2, keepdims=True)


@dataclass(frozen=True)
class CameraFrame:
    """One exposure. `depth_m` (H, W) true z-depth (inf = no hit), `gid` (H, W) geometry ids,
    `rgb` (H, W, 3) uint8, `T_map_cam` (4, 4) optical frame pose."""

    depth_m: np.ndarray
    gid: np.ndarray
    rgb: np.ndarray
    T_map_cam: np.ndarray
    intrinsics: Intrinsics

    def points_map(self, mask: np.ndarray) -> np.ndarray:
        """(N, 3) map points of the pixels selected by `mask` (H, W)."""
        p_cam = pixel_rays(self.intrinsics)[mask] * self.depth_m[mask][:, None]
        return p_cam @ self.T_map_cam[:3, :3].T + self.T_map_cam[:3, 3]


def render(scene: Scene, T_map_cam: np.ndarray, intr: Intrinsics) -> CameraFrame:
    """Ray-cast one RGB-D exposure from the optical frame pose `T_map_cam`."""
    rays_cam, unit_cam = _unit_rays32(intr)
    R = T_map_cam[:3, :3].astype(np.float32)
    d_map = rays_cam @ R.T
    z, gid, n = scene.cast(T_map_cam[:3, 3], d_map)
    sun = (R.T @ _SUN.astype(np.float32))  # light and view terms computed in the camera frame
    n_cam = n @ R
    shade = 0.35 + 0.35 * np.abs(n_cam @ sun) + 0.30 * np.abs(np.einsum("ijk,ijk->ij", n_cam, unit_cam))
    rgb = np.clip(scene.color[gid] * (shade[..., None] * 255.0) + 0.5, 0, 255).astype(np.uint8)
    return CameraFrame(z.astype(np.float64), gid, rgb, T_map_cam, intr)


def measure_depth(depth_true: np.ndarray, std_base: float, std_quad: float, quantum: float,
                  depth_min: float, depth_max: float, encoding: str, rng: np.random.Generator,
                  block: int = 1) -> np.ndarray:
    """Noisy depth image: 32FC1 metres (NaN = invalid) or 16UC1 millimetres (0 = invalid).

    The noise sigma is std_base + std_quad * z^2; one standard normal draw is shared by each
    `block` x `block` patch of pixels (stereo matching errors are correlated over the window).
    """
    z = depth_true
    H, W = z.shape
    valid = np.isfinite(z) & (z >= depth_min) & (z <= depth_max)
    field = rng.standard_normal((-(-H // block), -(-W // block)))
    field = np.repeat(np.repeat(field, block, axis=0), block, axis=1)[:H, :W]
    zn = np.where(valid, z + field * (std_base + std_quad * np.where(valid, z, 0.0) ** 2), np.nan)
    if encoding == "16UC1":
        mm = np.where(valid, np.clip(np.round(np.nan_to_num(zn) * 1000.0), 1, 65535), 0)
        return mm.astype(np.uint16)
    if quantum > 0:
        zn = np.round(zn / quantum) * quantum
    return zn.astype(np.float32)
