"""Simulated tracker defects on labeled frames: shuffling, occlusion, ghost markers, noise.

Shared by training (augmentation), evaluation and the replay publisher, so that every part
of the project means the same thing by "3 markers occluded, 2 ghosts". Positions in mm.
"""

from __future__ import annotations

import numpy as np

GHOST_NEAR_MM = (4.0, 25.0)
"""Range of distances from a real marker at which a 'near' ghost appears (reflections, merges)."""


def occlude(frame: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Copy of frame (M, 3) mm with k randomly chosen visible markers set to NaN."""
    out = np.array(frame, dtype=np.float64, copy=True)
    visible = np.flatnonzero(np.isfinite(out).all(axis=1))
    k = min(int(k), len(visible))
    if k > 0:
        out[rng.choice(visible, size=k, replace=False)] = np.nan
    return out


def ghosts(points: np.ndarray, g: int, rng: np.random.Generator) -> np.ndarray:
    """G ghost points (g, 3) mm around the finite points (N, 3).

    Half the ghosts (rounded up) sit 4-25 mm from a random real marker, the others anywhere in
    the points' bounding box grown by 20 mm: both kinds occur with optical trackers.
    """
    pts = points[np.isfinite(points).all(axis=1)]
    if g <= 0 or len(pts) == 0:
        return np.empty((0, 3))
    n_near = (g + 1) // 2
    direction = rng.normal(size=(n_near, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    near = pts[rng.integers(len(pts), size=n_near)] + direction * rng.uniform(
        *GHOST_NEAR_MM, size=(n_near, 1)
    )
    lo, hi = pts.min(axis=0) - 20.0, pts.max(axis=0) + 20.0
    far = rng.uniform(lo, hi, size=(g - n_near, 3))
    return np.concatenate([near, far])


def unlabeled_cloud(
    frame: np.ndarray, n_ghosts: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """What a tracker delivers from a labeled frame (M, 3) mm with NaN for missing markers.

    Returns (points (N, 3) mm, truth (N,) int): the visible markers and n_ghosts ghosts in a
    random order; truth holds each point's marker index, -1 for ghosts.
    """
    visible = np.flatnonzero(np.isfinite(frame).all(axis=1))
    pts = np.concatenate([frame[visible], ghosts(frame, n_ghosts, rng)])
    truth = np.concatenate([visible, np.full(len(pts) - len(visible), -1)])
    order = rng.permutation(len(pts))
    return pts[order], truth[order]


def mirror_x(points: np.ndarray) -> np.ndarray:
    """Points reflected through the y-z plane (x -> -x): a left hand becomes a right hand."""
    out = np.array(points, dtype=np.float64, copy=True)
    out[..., 0] *= -1.0
    return out
