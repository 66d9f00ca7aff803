"""Batched orthographic depth images of point clouds (Rosskamp et al. 2020, Sec. 3).

Points (B, P, 3) in mm, NaN rows for absent points, are seen through frames (B, 3, 3) (rows
u, v, d; see projection.py). In the image's normalized frame:

- x = image column / SIZE, y = image row / SIZE: the in-plane coordinates (u, v), centred
  and scaled by one factor so that the larger extent spans [MARGIN, 1 - MARGIN];
- depth value in [0.1, 1.0]: 1.0 for the nearest point (smallest coordinate along d), 0.1 for
  the farthest; the background is 0.

Each point is splatted as a 3x3-pixel disc; where discs overlap the nearer (larger) value wins.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import compiled

SIZE = 52
MARGIN = 0.1
DEPTH_NEAR, DEPTH_FAR = 1.0, 0.1
_DISC_OFFSETS = np.array([dy * SIZE + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)])
"""Flat-index offsets of the 3x3-pixel disc."""


class Normalization(NamedTuple):
    """Per-image map from the frame's coordinates (mm) to the normalized image frame."""

    centre: np.ndarray  # (B, 2) mm, in-plane centre
    scale: np.ndarray  # (B,) 1/mm, in-plane scale
    z_near: np.ndarray  # (B,) mm, smallest coordinate along d
    z_span: np.ndarray  # (B,) mm, depth range (at least 1 mm)

    def mm_per_unit(self) -> np.ndarray:
        """(B, 3) mm per normalized unit along x, y and depth value."""
        out = np.empty((len(self.scale), 3))
        out[:, 0] = out[:, 1] = 1.0 / self.scale
        out[:, 2] = self.z_span / (DEPTH_NEAR - DEPTH_FAR)
        return out


def _local(points: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Points (B, P, 3) in each frame's coordinates (u, v, d), mm: each coordinate the sum
    (x f0 + y f1) + z f2 of elementwise products, not matmul's BLAS (whose order and fused
    multiply-adds vary with the machine), so that the compiled kernel gives the same bits.
    """
    return ((points[..., 0, None] * frames[:, None, :, 0]
             + points[..., 1, None] * frames[:, None, :, 1])
            + points[..., 2, None] * frames[:, None, :, 2])


def _fit(local: np.ndarray) -> Normalization:
    """The normalization that fits the finite local points (B, P, 3) mm of each image."""
    if np.isnan(local).any():
        lo, hi = np.nanmin(local, axis=1), np.nanmax(local, axis=1)
    else:
        lo, hi = local.min(axis=1), local.max(axis=1)
    extent = np.maximum((hi - lo)[:, :2].max(axis=1), 1.0)
    return Normalization(
        centre=(lo[:, :2] + hi[:, :2]) / 2.0,
        scale=(1.0 - 2.0 * MARGIN) / extent,
        z_near=lo[:, 2],
        z_span=np.maximum(hi[:, 2] - lo[:, 2], 1.0),
    )


def _normalized(local: np.ndarray, norm: Normalization) -> np.ndarray:
    out = np.empty_like(local)
    out[..., :2] = 0.5 + (local[..., :2] - norm.centre[:, None]) * norm.scale[:, None, None]
    z = (local[..., 2] - norm.z_near[:, None]) / norm.z_span[:, None]
    out[..., 2] = DEPTH_NEAR - (DEPTH_NEAR - DEPTH_FAR) * z
    return out


def to_image_frame(points: np.ndarray, frames: np.ndarray, norm: Normalization) -> np.ndarray:
    """Points (B, P, 3) mm -> normalized (x, y, depth value) (B, P, 3); NaN stays NaN."""
    return _normalized(_local(points, frames), norm)


def from_image_frame(coords: np.ndarray, frames: np.ndarray, norm: Normalization) -> np.ndarray:
    """Normalized (x, y, depth value) (B, P, 3) -> points (B, P, 3) mm (inverts to_image_frame)."""
    xy = (coords[..., :2] - 0.5) / norm.scale[:, None, None] + norm.centre[:, None]
    z = (DEPTH_NEAR - coords[..., 2]) / (DEPTH_NEAR - DEPTH_FAR)
    local = np.concatenate([xy, (norm.z_near[:, None] + z * norm.z_span[:, None])[..., None]], -1)
    return local @ frames


def render(coords: np.ndarray) -> np.ndarray:
    """Depth images (B, 1, SIZE, SIZE) float32 from normalized coordinates (B, P, 3)."""
    b, p, _ = coords.shape
    ok = np.isfinite(coords).all(axis=-1)
    bi, pi = np.nonzero(ok)
    c = coords[bi, pi]
    # fitted points lie in [MARGIN, 1 - MARGIN], so a disc never leaves the image; points of
    # another fit (targets) may, and are clipped
    col = np.minimum(np.maximum((c[:, 0] * SIZE).astype(np.int64), 1), SIZE - 2)
    row = np.minimum(np.maximum((c[:, 1] * SIZE).astype(np.int64), 1), SIZE - 2)
    flat = ((bi * SIZE + row) * SIZE + col)[:, None] + _DISC_OFFSETS[None]
    img = np.zeros(b * SIZE * SIZE, dtype=np.float32)
    vals = np.broadcast_to(c[:, 2:3].astype(np.float32), flat.shape)
    np.maximum.at(img, flat.ravel(), vals.ravel())
    return img.reshape(b, 1, SIZE, SIZE)


def depth_images(
    points: np.ndarray, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray, Normalization]:
    """Images (B, 1, SIZE, SIZE), normalized coords (B, P, 3) and the normalization, at once.

    Compiled (``_view_kernel.depth_images``, the same values) when built; else numpy.
    """
    if compiled.kernel is None or not compiled.float64(points, frames):
        return _depth_images_numpy(points, frames)
    imgs, coords, centre, scale, z_near, z_span = compiled.kernel.depth_images(points, frames)
    return imgs, coords, Normalization(centre, scale, z_near, z_span)


def _depth_images_numpy(
    points: np.ndarray, frames: np.ndarray
) -> tuple[np.ndarray, np.ndarray, Normalization]:
    """``depth_images`` in numpy (the kernel's reference)."""
    local = _local(points, frames)
    norm = _fit(local)
    coords = _normalized(local, norm)
    return render(coords), coords, norm
