"""Frame-to-frame label tracking and two-hand separation (positions in mm).

``HandTracker`` carries one hand's labels between frames and decides when the CNN relabels;
``split_hands`` / ``HandSplitter`` divide one unlabeled cloud into hands and tell left from right.
"""

from .hands import HandCluster, HandSplitter, SplitConfig, side_from_triad
from .tracker import HandTracker, TrackerConfig, TrackResult

__all__ = [
    "HandCluster",
    "HandSplitter",
    "HandTracker",
    "SplitConfig",
    "TrackResult",
    "TrackerConfig",
    "side_from_triad",
]
