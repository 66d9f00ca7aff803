"""Is a labeling kinematically possible? The IK residual decides.

A labeling is plausible when the hand model, within its joint limits, reproduces the labeled
markers: the RMS marker residual stays under ``PLAUSIBLE_RMS_MM`` and no single marker is off
by more than ``PLAUSIBLE_MAX_MM``. Swapped labels (two fingertips exchanged, a thumb marker
given to a finger) force the model into a pose it cannot reach and leave a large error on the
swapped markers. The thresholds were chosen on han2018 Users 1-3 (training users; User 4 is
held out), see docs/ik.md for the distributions and the detection and false-flag rates.
"""

from __future__ import annotations

from typing import NamedTuple

from .solver import IKResult

PLAUSIBLE_RMS_MM = 6.0
"""Largest RMS marker residual (mm) of a plausible labeling."""
PLAUSIBLE_MAX_MM = 11.0
"""Largest single-marker residual (mm) of a plausible labeling."""


class Plausibility(NamedTuple):
    """The verdict and the numbers behind it (mm)."""

    ok: bool
    reason: str
    """Empty when plausible; otherwise which test failed, with the numbers."""
    rms_mm: float
    max_mm: float


def check_plausibility(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                       max_mm: float = PLAUSIBLE_MAX_MM) -> Plausibility:
    """Judge an IK result; an unsolved result (ok False) is never plausible."""
    worst = float(result.marker_errors_mm.max()) if len(result.marker_errors_mm) else 0.0
    if not result.ok:
        return Plausibility(False, f"not solved: {result.reason}", result.residual_mm, worst)
    if result.residual_mm > rms_mm:
        return Plausibility(False, f"rms residual {result.residual_mm:.1f} mm > {rms_mm:.1f} mm",
                            result.residual_mm, worst)
    if worst > max_mm:
        return Plausibility(False, f"a marker is off by {worst:.1f} mm > {max_mm:.1f} mm",
                            result.residual_mm, worst)
    return Plausibility(True, "", result.residual_mm, worst)


def is_plausible(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                 max_mm: float = PLAUSIBLE_MAX_MM) -> bool:
    """True when the labeling behind an IK result is kinematically possible."""
    return check_plausibility(result, rms_mm, max_mm).ok
