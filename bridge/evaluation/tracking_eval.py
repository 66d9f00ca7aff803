"""The tracker alone on recordings, with an oracle labeler: how often is tracking right.

::

    python -m bridge.evaluation.tracking_eval [--data PATH ...] [--every K] [--no-shape]
                                              [--no-release]

Each recording (one hand, every frame shuffled) runs through a fresh ``HandTracker`` whose
labeler answers from the ground truth (keeping the carried labels it is given, as the real one
does), and without a plausibility check: what is measured is what tracking itself carries,
swaps included. Prints the fraction of frames with every point labeled right, CNN (oracle)
calls per frame and tracker time per frame. Default data: han2018 User 4 capture2 (every third
sequence), from ``../shared/data`` next to the repository. The tracker leaves labels that only
its shape test doubts for the IK check to judge (since 9c85990), so without the check this is
well below what the bridge gets (84.8 % against 98.3 % before; docs/service.md, Tracking).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..markerset import default_markerset
from ..recordings import find_recordings, load_recording
from ..tracking.tracker import HandTracker, TrackerConfig

DEFAULT_DATA = Path(__file__).resolve().parents[2].parent / "shared/data/han2018/User4/capture2"


class OracleResult(NamedTuple):
    """Labels of an oracle call, as the real LabelResult has them."""

    labels: np.ndarray
    method: str
    cost_mm2: float = 0.0


class OracleLabeler:
    """Answers from the truth of the current frame (set ``truth`` first); keeps known labels."""

    def __init__(self) -> None:
        self.truth = np.empty(0, dtype=np.int64)
        self.calls = 0

    def label(self, points_mm: np.ndarray, *, method: str, side: str,
              known: np.ndarray | None = None) -> OracleResult:
        """The true labels, except those already taken by ``known``."""
        self.calls += 1
        labels = self.truth.copy()
        if known is not None:
            keep = known >= 0
            labels[~keep & np.isin(labels, known[keep])] = -1
            labels[keep] = known[keep]
        return OracleResult(labels, method)


def evaluate(paths: list[Path], config: TrackerConfig, seed: int = 0) -> dict[str, float]:
    """Accuracy, calls per frame and microseconds per frame over the recordings."""
    ms = default_markerset()
    rng = np.random.default_rng(seed)
    good = frames = calls = 0
    elapsed = 0.0
    for path in paths:
        rec = load_recording(path)
        oracle = OracleLabeler()
        tracker = HandTracker(oracle.label, rec.side or "right", len(ms), config)
        for f, frame in enumerate(rec.in_markerset(ms)):
            vis = np.flatnonzero(np.isfinite(frame[:, 0]))
            order = rng.permutation(len(vis))
            oracle.truth = vis[order]
            t = time.perf_counter()
            res = tracker.update(frame[vis][order], f * round(1e9 / rec.rate_hz))
            elapsed += time.perf_counter() - t
            good += bool(np.array_equal(res.labels, oracle.truth))
            frames += 1
        calls += oracle.calls
    n = max(frames, 1)
    return {"frames": frames, "accuracy": good / n, "calls_per_frame": calls / n,
            "us_per_frame": 1e6 * elapsed / n}


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", nargs="+", default=[str(DEFAULT_DATA)], metavar="PATH")
    p.add_argument("--every", type=int, default=3, metavar="K", help="every K-th recording")
    p.add_argument("--no-shape", action="store_true", help="no swap search")
    p.add_argument("--no-release", action="store_true", help="no release of suspect labels")
    args = p.parse_args(argv)
    config = TrackerConfig(shape_weight_mm2=0.0 if args.no_shape else 16.0,
                           suspect_z2=0.0 if args.no_release else 9.0)
    paths = find_recordings(args.data)[:: args.every]
    r = evaluate(paths, config)
    print(f"{len(paths)} recordings, {r['frames']} frames: {100 * r['accuracy']:.1f} % of frames "
          f"fully right, {r['calls_per_frame']:.3f} labeler calls per frame, "
          f"{r['us_per_frame']:.0f} us per frame")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
