"""Training samples: han2018 frames made right-handed, corrupted and projected on the fly.

All positions in mm. Left hands are mirrored (x -> -x) into right hands, as the labeler does
at run time, so one network serves both sides.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..labeling import image
from ..labeling.corruption import ghosts, mirror_x
from ..labeling.projection import (
    palm_frames,
    pca_frames,
    random_directions,
    random_frames,
    view_frames,
)
from ..markerset import MarkerSet
from ..recordings import find_recordings, load_recording

log = logging.getLogger(__name__)
MAX_GHOSTS = 3
MAX_OCCLUDED = 5


def load_frames(paths: list[Path | str], markerset: MarkerSet) -> np.ndarray:
    """All frames of the recordings under paths as right hands, shape (F, M, 3) mm."""
    out = []
    files = find_recordings(list(paths))
    for i, f in enumerate(files):
        rec = load_recording(f)
        frames = rec.in_markerset(markerset)
        out.append(mirror_x(frames) if rec.side == "left" else frames)
        if (i + 1) % 100 == 0 or i + 1 == len(files):
            log.info("loaded %d/%d recordings", i + 1, len(files))
    frames = np.concatenate(out)
    return frames[np.isfinite(frames).all(axis=(1, 2))]


def _rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    return np.swapaxes(random_frames(n, rng), 1, 2)


def batch_frames(
    method: str, observed: np.ndarray, truth: np.ndarray, triad: tuple[int, int, int],
    rng: np.random.Generator,
) -> np.ndarray:
    """Projection frames (B, 3, 3) for a batch, exactly as the labeler computes them.

    observed: (B, P, 3) mm, NaN padded; truth: (B, M, 3) mm, the true marker positions.
    PalmP uses the true triad (the labeler uses the detected one).
    """
    b = len(observed)
    if method == "rpa":
        return view_frames(observed, random_directions(b, rng))
    if method == "pca":
        return pca_frames(observed)
    if method == "palmp":
        return palm_frames(observed, truth[:, list(triad)])
    raise ValueError(f"unknown method {method!r}; known: rpa, pca, palmp")


class Batch(NamedTuple):
    """A training batch; coords in the images' normalized frames."""

    images: np.ndarray  # (B, 1, 52, 52) float32
    targets: np.ndarray  # (B, M, 3) float32, true marker coords
    observed: np.ndarray  # (B, P, 3) observed point coords, NaN padded
    truth: np.ndarray  # (B, P) int, marker index of each observed point, -1 ghost or absent
    mm_per_unit: np.ndarray  # (B, 3)


def make_batch(
    frames: np.ndarray, method: str, triad: tuple[int, int, int], rng: np.random.Generator,
    augment: bool = True, n_occluded: int | None = None, n_ghosts: int | None = None,
) -> Batch:
    """A batch of images and targets from clean frames (B, M, 3) mm.

    Augmentation: a uniform random rotation, hand scale 0.8-1.2, 0.5 mm Gaussian noise,
    0-5 occluded markers (for PalmP at most one of the triad, as the labeler runs PalmP with
    two triad markers seen) and 0-3 ghosts (see bridge.labeling.corruption.ghosts).
    """
    b, m, _ = frames.shape
    centre = frames.mean(axis=1, keepdims=True)
    pts = frames - centre
    if augment:
        pts = np.einsum("bij,bmj->bmi", _rotations(b, rng), pts)
        pts = pts * rng.uniform(0.8, 1.2, size=(b, 1, 1))
        pts = pts + rng.normal(scale=0.5, size=pts.shape)
    truth = pts.copy()
    k_occ = (rng.integers(0, MAX_OCCLUDED + 1, size=b) if n_occluded is None
             else np.full(b, n_occluded))
    k_gh = rng.integers(0, MAX_GHOSTS + 1, size=b) if n_ghosts is None else np.full(b, n_ghosts)
    observed = np.full((b, m + MAX_GHOSTS, 3), np.nan)
    observed[:, :m] = pts
    keys = rng.random((b, m))
    if method == "palmp":  # two triad markers stay seen: the labeler places a missing third
        keep = np.array(triad)[np.argsort(rng.random((b, 3)), axis=1)[:, :2]]
        keys[np.arange(b)[:, None], keep] += 2.0
    ranks = np.argsort(np.argsort(keys, axis=1), axis=1)
    observed[:, :m][ranks < k_occ[:, None]] = np.nan
    for i in np.flatnonzero(k_gh):
        observed[i, m : m + k_gh[i]] = ghosts(observed[i, :m], int(k_gh[i]), rng)
    fr = batch_frames(method, observed, truth, triad, rng)
    imgs, coords, norm = image.depth_images(observed, fr)
    targets = image.to_image_frame(truth, fr, norm)
    index = np.where(np.arange(m + MAX_GHOSTS) < m, np.arange(m + MAX_GHOSTS), -1)
    index = np.where(np.isfinite(observed).all(axis=-1), index[None], -1)
    return Batch(imgs, targets.astype(np.float32), coords, index, norm.mm_per_unit())

