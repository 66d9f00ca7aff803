"""Synthetic hands for tests, the IK evaluation and the benchmark (seeded, numpy only).

Poses are sampled within the joint limits: keyframes with every angle uniform in its range
(finger abduction within its range times cos(MCP flexion), the solver's flexion-dependent
abduction limit; the DIP at 2/3 of the PIP plus a uniform deviation of up to
``DIP_DEVIATION_DEG``, clipped to its limits) and a uniformly random wrist orientation, joined
by smooth interpolation at 120 Hz (angles cosine-eased, the wrist slerped), so that
consecutive frames are what a warm start sees live. Markers are the model's, in mm, with
Gaussian noise and missing markers.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from .calibration import Calibration
from .hand_model import HandModel
from .joints import DIP_PIP_RATIO, FINGERS, JOINT_GROUPS, JOINT_NAMES, JOINTS

DIP_DEVIATION_DEG = 15.0
_LOWER = np.array([j.lower_rad for j in JOINTS])
_UPPER = np.array([j.upper_rad for j in JOINTS])


class Sequence(NamedTuple):
    """Ground truth and observations of one synthetic hand."""

    truth: HandModel
    q: np.ndarray
    """(F, nq) canonical configurations."""
    markers_mm: np.ndarray
    """(F, M, 3) observed markers, mm, world frame of the hand's side, NaN = missing."""


def random_angles(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 21) joint angles uniform within the limits, DIPs tied to the PIPs (see module).

    Finger MCP abduction is uniform within its limit times cos(MCP flexion) (the range closes
    as the MCP flexes, as the solver's soft limit assumes).
    """
    a = rng.uniform(_LOWER, _UPPER, size=(n, len(JOINTS)))
    for f in FINGERS:
        i_a, i_f = JOINT_NAMES.index(f"{f}_mcp_abduction"), JOINT_NAMES.index(f"{f}_mcp_flexion")
        a[:, i_a] *= np.cos(np.clip(a[:, i_f], 0.0, np.pi / 2))
    dev = np.radians(DIP_DEVIATION_DEG)
    for i_dip, i_pip in zip(JOINT_GROUPS["dip"], JOINT_GROUPS["pip"]):
        a[:, i_dip] = DIP_PIP_RATIO * a[:, i_pip] + rng.uniform(-dev, dev, size=n)
    return np.clip(a, _LOWER, _UPPER)


def trajectory(model: HandModel, rng: np.random.Generator, n_frames: int,
               keyframe_every: int = 60) -> np.ndarray:
    """(n_frames, nq) smooth canonical configurations through random keyframes."""
    n_key = n_frames // keyframe_every + 2
    angles = random_angles(rng, n_key)
    rots = Rotation.random(n_key, random_state=rng)
    pos = rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.4], size=(n_key, 3))
    t = np.arange(n_frames) / keyframe_every
    k = np.floor(t).astype(int)
    s = 0.5 - 0.5 * np.cos(np.pi * (t - k))[:, None]
    a = angles[k] * (1 - s) + angles[k + 1] * s
    p = pos[k] * (1 - s) + pos[k + 1] * s
    quat = Slerp(np.arange(n_key), rots)(k + s[:, 0]).as_quat()  # x, y, z, w
    return np.concatenate([p, quat, a], axis=1)


def observe(model: HandModel, q: np.ndarray, rng: np.random.Generator, noise_mm: float = 0.5,
            max_missing: int = 3) -> np.ndarray:
    """(F, M, 3) mm: the model's markers for each configuration, noisy, 0..max_missing NaN."""
    x = np.stack([model.marker_positions_mm(qi) for qi in q])
    x += rng.normal(0.0, noise_mm, size=x.shape)
    n_m = x.shape[1]
    for f, k in enumerate(rng.integers(0, max_missing + 1, size=len(x))):
        x[f, rng.choice(n_m, size=k, replace=False)] = np.nan
    return x


def synthetic_hand(base: Calibration, rng: np.random.Generator, n_frames: int,
                   scale_range: tuple[float, float] = (0.8, 1.2), side: str | None = None,
                   noise_mm: float = 0.5, max_missing: int = 3) -> Sequence:
    """A hand of a random size (base scaled) and side, moving through n_frames frames."""
    side = side or ("left" if rng.random() < 0.5 else "right")
    truth = HandModel.build(base.scaled(float(rng.uniform(*scale_range))), side=side)
    q = trajectory(truth, rng, n_frames)
    return Sequence(truth, q, observe(truth, q, rng, noise_mm, max_missing))
