"""Is a labeling kinematically possible? The IK residual decides.

A labeling is plausible when the hand model, within its joint limits, reproduces the labeled
markers without straining its soft terms: the RMS marker residual stays under
``PLAUSIBLE_RMS_MM``, no DIP is pulled more than ``PLAUSIBLE_DIP_TIE_DEG`` off its tie to the
PIP, and no marker is off by more than ``PLAUSIBLE_MAX_SIGMA`` times its usual residual
(``MARKER_SIGMA_MM``: a fingertip is fitted to about 1.5 mm, a knuckle marker to about 3 mm,
so a 6 mm error means more on a tip). Swapped labels (two fingertips exchanged, a thumb marker
given to a finger) force the model into a pose that cannot reproduce them: a large error on
the swapped markers, or a DIP bent hard against its tie.

The numbers come from han2018 Users 1-3 (training users; User 4 is held out): the per-marker
RMS residuals after per-recording calibration, and thresholds that flag about 1 % of true
labelings. docs/ik.md gives the detection and false-flag rates and their limits (adjacent
fingertips of a curled hand, or a thumb tip pinching a fingertip, can be only 10-25 mm apart).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .solver import IKResult

PLAUSIBLE_RMS_MM = 6.0
"""Largest RMS marker residual (mm) of a plausible labeling."""
PLAUSIBLE_DIP_TIE_DEG = 30.0
"""Largest pull of a DIP off its soft tie to the PIP (``IKResult.dip_tie_rad``), degrees: the
tie is part of the IK cost, and a swapped fingertip is often fitted by bending a DIP against it."""
PLAUSIBLE_MAX_SIGMA = 5.0
"""Largest error of any one marker, in units of that marker's ``MARKER_SIGMA_MM``."""
MARKER_SIGMA_MM: dict[str, float] = {
    "ThumbCMC": 2.77, "ThumbMCP": 2.47, "ThumbIP": 2.52, "ThumbTip": 1.72,
    "IndexMCP": 2.96, "IndexPIP": 2.48, "IndexTip": 1.90,
    "MiddleMCP": 2.86, "MiddlePIP": 2.29, "MiddleTip": 1.45,
    "RingMCP": 2.84, "RingPIP": 2.24, "RingTip": 1.37,
    "PinkyMCP": 3.39, "PinkyPIP": 2.49, "PinkyTip": 1.50,
    "BackHand1": 3.04, "BackHand2": 2.71, "BackHand3": 2.84,
}
"""RMS residual of each han19 marker after calibration, mm (han2018 Users 1-3, 13,000 frames)."""
DEFAULT_SIGMA_MM = 2.5
"""The usual residual of a marker not in ``MARKER_SIGMA_MM`` (another marker set), mm."""

_HAN19_ORDER = tuple(MARKER_SIGMA_MM)


def marker_sigma_mm(names: tuple[str, ...] | list[str]) -> np.ndarray:
    """The usual residual (mm) of each named marker, ``DEFAULT_SIGMA_MM`` for unknown names."""
    return np.array([MARKER_SIGMA_MM.get(n, DEFAULT_SIGMA_MM) for n in names])


_HAN19_SIGMA = marker_sigma_mm(_HAN19_ORDER)


class Plausibility(NamedTuple):
    """The verdict and the numbers behind it."""

    ok: bool
    reason: str
    """Empty when plausible; otherwise which test failed, with the numbers."""
    rms_mm: float
    max_mm: float
    """The largest single-marker error, mm."""
    max_sigma: float
    """The largest single-marker error in units of its usual residual."""
    dip_tie_deg: float
    """The largest pull of a DIP off its tie, degrees."""


def check_plausibility(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                       max_sigma: float = PLAUSIBLE_MAX_SIGMA,
                       dip_tie_deg: float = PLAUSIBLE_DIP_TIE_DEG,
                       sigma_mm: np.ndarray | None = None) -> Plausibility:
    """Judge an IK result; an unsolved result (ok False) is never plausible.

    sigma_mm: (M,) usual residual per marker; default: the han19 table when M is 19, else
    ``DEFAULT_SIGMA_MM`` for every marker.
    """
    err = np.asarray(result.marker_errors_mm, dtype=np.float64)
    if sigma_mm is None:
        sigma_mm = _HAN19_SIGMA if len(err) == len(_HAN19_SIGMA) else DEFAULT_SIGMA_MM
    scores = err / sigma_mm
    worst = int(np.argmax(scores)) if len(err) else 0
    worst_mm = float(err[worst]) if len(err) else 0.0
    worst_sigma = float(scores[worst]) if len(err) else 0.0

    tie = float(np.degrees(np.abs(result.dip_tie_rad).max())) if len(result.dip_tie_rad) else 0.0

    def verdict(ok: bool, reason: str) -> Plausibility:
        return Plausibility(ok, reason, float(result.residual_mm), worst_mm, worst_sigma, tie)

    if not result.ok:
        return verdict(False, f"not solved: {result.reason}")
    if result.residual_mm > rms_mm:
        return verdict(False, f"rms residual {result.residual_mm:.1f} mm > {rms_mm:.1f} mm")
    if worst_sigma > max_sigma:
        return verdict(False, f"marker {worst} is off by {worst_mm:.1f} mm = "
                              f"{worst_sigma:.1f} sigma > {max_sigma:.1f}")
    if tie > dip_tie_deg:
        return verdict(False, f"a DIP is {tie:.0f} deg off its tie to the PIP > {dip_tie_deg:.0f}")
    return verdict(True, "")


def is_plausible(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                 max_sigma: float = PLAUSIBLE_MAX_SIGMA,
                 dip_tie_deg: float = PLAUSIBLE_DIP_TIE_DEG) -> bool:
    """True when the labeling behind an IK result is kinematically possible."""
    return check_plausibility(result, rms_mm, max_sigma, dip_tie_deg).ok
