"""A marker recording in memory: frames in millimetres with NaN for missing markers."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MissingMarkers, RecordingError
from ..markerset import MarkerSet

_PREFIX = re.compile(r"^(?:.*:)?(?:\d+_)?")


def marker_label(name: str) -> str:
    """The marker label inside a tracker name: ``Hand:00_ThumbCMC`` -> ``ThumbCMC``."""
    return _PREFIX.sub("", name.strip(), count=1)


def side_from_name(text: str) -> str | None:
    """``"left"`` or ``"right"`` when a file or asset name says so, else None."""
    low = text.lower()
    left, right = "left" in low, "right" in low
    return "left" if left and not right else "right" if right and not left else None


@dataclass
class Recording:
    """Marker frames of one hand (or one capture volume).

    frames: shape (F, M, 3), millimetres, the tracker's frame (right-handed), NaN where a
    marker is missing. names: the M marker names as the file gives them. rate_hz: frame rate.
    """

    frames: np.ndarray
    names: list[str]
    rate_hz: float
    path: Path | None = None
    side: str | None = None
    labels: list[str] = field(init=False)

    def __post_init__(self) -> None:
        self.frames = np.asarray(self.frames, dtype=np.float64)
        if self.frames.ndim != 3 or self.frames.shape[2] != 3:
            raise RecordingError(f"frames must have shape (F, M, 3), got {self.frames.shape}")
        if self.frames.shape[1] != len(self.names):
            raise RecordingError(
                f"{self.frames.shape[1]} marker columns but {len(self.names)} names"
            )
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise RecordingError(
                f"{self.path or 'recording'}: frame rate must be positive, got {self.rate_hz}"
            )
        self.frames[~np.isfinite(self.frames)] = np.nan
        self.labels = [marker_label(n) for n in self.names]
        repeated = sorted({lab for lab in self.labels if self.labels.count(lab) > 1})
        if repeated:
            raise RecordingError(
                f"{self.path or 'recording'}: marker labels repeat ({', '.join(repeated)}): "
                "one hand per recording (export each hand asset to its own file)"
            )
        if self.side is None:
            hint = " ".join([str(self.path or "")] + self.names[:1])
            self.side = side_from_name(hint)

    def __len__(self) -> int:
        return len(self.frames)

    def in_markerset(self, markerset: MarkerSet) -> np.ndarray:
        """Frames with columns in marker-set order, shape (F, len(markerset), 3), mm.

        Markers of the file outside the set are left out; raises MissingMarkers naming the
        markers of the set the file lacks.
        """
        missing = [n for n in markerset.names if n not in self.labels]
        if missing:
            raise MissingMarkers(missing, str(self.path or ""))
        cols = [self.labels.index(n) for n in markerset.names]
        return self.frames[:, cols]

    def unknown_markers(self, markerset: MarkerSet) -> list[str]:
        """Names in the file that the marker set does not define."""
        return [
            n for n, lab in zip(self.names, self.labels, strict=True) if lab not in markerset.names
        ]

    def resampled(self, rate_hz: float) -> Recording:
        """The recording at another frame rate: each marker's positions (mm) linearly
        interpolated at the new frame times (frame k at k / rate_hz s, up to the last frame's
        time), so the hand moves at its recorded speed; NaN where either neighbouring recorded
        frame lacks the marker. The same frames when rate_hz is the recording's rate (or there
        are fewer than two), at rate_hz.
        """
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise RecordingError(f"resample rate must be positive, got {rate_hz}")
        if round(rate_hz, 6) == round(self.rate_hz, 6) or len(self.frames) < 2:
            return Recording(self.frames.copy(), list(self.names), float(rate_hz), self.path,
                             self.side)
        n = int(np.floor((len(self.frames) - 1) * rate_hz / self.rate_hz + 1e-9)) + 1
        at = np.arange(n) * (self.rate_hz / rate_hz)  # new frame times, in recorded frames
        lo = np.minimum(at.astype(np.int64), len(self.frames) - 2)
        w = (at - lo)[:, None, None]
        frames = (1.0 - w) * self.frames[lo] + w * self.frames[lo + 1]  # NaN spreads
        whole = np.rint(at).astype(np.int64)
        exact = np.abs(at - whole) < 1e-9  # absolute: frame indices grow, the ratio does not
        frames[exact] = self.frames[whole[exact]]  # a recorded frame: no neighbour needed
        return Recording(frames, list(self.names), float(rate_hz), self.path, self.side)
