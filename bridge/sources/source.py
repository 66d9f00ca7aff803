"""The one small protocol every marker source implements, and the frame it yields."""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np


class SourceFrame(NamedTuple):
    """One tracker frame of unlabeled points.

    points_mm: (N, 3) float64, finite, millimetres, the tracker's right-handed frame, in the
    order the tracker (or the replay's shuffle) gives them. frame_number: increases by one per
    tracker frame. timestamp_ns: the tracker's clock (any epoch). truth_labels / truth_hand:
    (N,) int64 ground truth per point (marker-set index and hand index, -1 for a ghost), or
    None for a live source without truth. marker_ids: (N,) tracker ids or None.
    """

    points_mm: np.ndarray
    frame_number: int
    timestamp_ns: int
    truth_labels: np.ndarray | None = None
    truth_hand: np.ndarray | None = None
    marker_ids: np.ndarray | None = None


@runtime_checkable
class MarkerSource(Protocol):
    """An iterable of SourceFrames with a few capability flags (cf. libmotioncapture).

    rate_hz: nominal frame rate. self_paced: True when iteration blocks until the tracker
    delivers (live); False when the consumer must schedule frames itself (file replay).
    hand_sides: the side of each truth hand index ("left"/"right"); empty without truth.
    """

    rate_hz: float
    self_paced: bool
    hand_sides: tuple[str, ...]

    def __iter__(self) -> Iterator[SourceFrame]: ...

    def close(self) -> None: ...
