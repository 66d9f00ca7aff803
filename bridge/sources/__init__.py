"""Marker sources behind one protocol: file replay (with truth) and OptiTrack NatNet (live).

    source = ReplaySource.from_paths(["left.trc", "right.trc"], ReplayConfig(ghosts=2))
    for frame in source:          # SourceFrame(points_mm (N, 3), frame_number, timestamp_ns,
        ...                       #             truth_labels, truth_hand, marker_ids)

``NatNetSource`` (``bridge.sources.natnet``) imports the ``natnet`` package only when built.
"""

from .replay import ReplayConfig, ReplaySource
from .source import MarkerSource, SourceFrame

__all__ = ["MarkerSource", "ReplayConfig", "ReplaySource", "SourceFrame"]
