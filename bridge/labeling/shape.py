"""Shape consistency of a labeling: distances between labeled markers against a population's.

Many marker pairs keep their distance in every pose: the palm is rigid and a marker over a
joint stays near it. PAIRS lists the pairs of the han19 marker set whose distance varies by
less than 12 % over han2018 Users 1-3 (the training users, 6000 frames each), in units of the
user's triad size (the median mean side of the back-of-hand triad): mean and standard
deviation. A labeling's shape cost fits one scale to its labeled pairs and sums their squared
z-scores, each at most Z2_CAP, so one wrong marker costs a bounded amount.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..markerset import MarkerSet

PAIRS: tuple[tuple[str, str, float, float], ...] = (
    ("ThumbCMC", "ThumbMCP", 0.948, 0.110), ("ThumbCMC", "ThumbIP", 1.773, 0.144),
    ("ThumbCMC", "ThumbTip", 2.372, 0.160), ("ThumbCMC", "IndexMCP", 2.235, 0.088),
    ("ThumbCMC", "IndexPIP", 2.813, 0.240), ("ThumbCMC", "MiddleMCP", 2.570, 0.134),
    ("ThumbCMC", "RingMCP", 2.663, 0.170), ("ThumbCMC", "PinkyMCP", 2.717, 0.169),
    ("ThumbCMC", "BackHand1", 1.913, 0.075), ("ThumbCMC", "BackHand2", 1.859, 0.076),
    ("ThumbCMC", "BackHand3", 1.127, 0.079), ("ThumbMCP", "ThumbIP", 0.867, 0.102),
    ("ThumbMCP", "ThumbTip", 1.526, 0.121), ("ThumbMCP", "IndexMCP", 1.906, 0.210),
    ("ThumbMCP", "BackHand1", 2.329, 0.138), ("ThumbMCP", "BackHand2", 2.553, 0.111),
    ("ThumbMCP", "BackHand3", 1.773, 0.184), ("ThumbIP", "BackHand1", 2.725, 0.264),
    ("ThumbIP", "BackHand2", 3.143, 0.196), ("ThumbIP", "BackHand3", 2.391, 0.227),
    ("ThumbTip", "BackHand2", 3.514, 0.359), ("ThumbTip", "BackHand3", 2.855, 0.266),
    ("IndexMCP", "IndexTip", 1.482, 0.135), ("IndexMCP", "RingMCP", 1.357, 0.158),
    ("IndexMCP", "RingTip", 2.066, 0.229), ("IndexMCP", "PinkyMCP", 1.957, 0.191),
    ("IndexMCP", "BackHand1", 2.027, 0.107), ("IndexMCP", "BackHand2", 2.773, 0.103),
    ("IndexMCP", "BackHand3", 2.013, 0.115), ("IndexPIP", "BackHand1", 2.644, 0.146),
    ("IndexPIP", "BackHand2", 3.408, 0.157), ("IndexPIP", "BackHand3", 2.723, 0.132),
    ("MiddleMCP", "MiddlePIP", 0.901, 0.094), ("MiddleMCP", "MiddleTip", 1.638, 0.150),
    ("MiddleMCP", "BackHand1", 1.842, 0.102), ("MiddleMCP", "BackHand2", 2.686, 0.100),
    ("MiddleMCP", "BackHand3", 2.180, 0.105), ("MiddlePIP", "BackHand1", 2.541, 0.136),
    ("MiddlePIP", "BackHand2", 3.334, 0.204), ("MiddlePIP", "BackHand3", 2.866, 0.173),
    ("RingMCP", "RingPIP", 0.841, 0.089), ("RingMCP", "RingTip", 1.472, 0.117),
    ("RingMCP", "BackHand1", 1.627, 0.124), ("RingMCP", "BackHand2", 2.470, 0.115),
    ("RingMCP", "BackHand3", 2.226, 0.113), ("RingPIP", "BackHand1", 2.283, 0.129),
    ("RingPIP", "BackHand2", 3.033, 0.216), ("RingPIP", "BackHand3", 2.781, 0.187),
    ("PinkyMCP", "PinkyTip", 1.340, 0.116), ("PinkyMCP", "BackHand1", 1.428, 0.149),
    ("PinkyMCP", "BackHand2", 2.175, 0.134), ("PinkyMCP", "BackHand3", 2.240, 0.110),
    ("PinkyPIP", "BackHand1", 2.005, 0.158), ("PinkyPIP", "BackHand2", 2.683, 0.206),
    ("PinkyPIP", "BackHand3", 2.670, 0.202), ("BackHand1", "BackHand2", 0.904, 0.077),
    ("BackHand1", "BackHand3", 1.030, 0.071), ("BackHand2", "BackHand3", 1.069, 0.068),
)
"""(marker, marker, mean distance, standard deviation), both in triad sizes."""
Z2_CAP = 16.0
"""Most a pair adds to the shape cost: a pair 4 standard deviations off counts as wrong."""


class ShapePrior(NamedTuple):
    """PAIRS as marker indices of one marker set: a, b (K,), mean and sd (K,) triad sizes;
    n: the marker set's size.
    """

    n: int
    a: np.ndarray
    b: np.ndarray
    mean: np.ndarray
    sd: np.ndarray

    @classmethod
    def of(cls, markerset: MarkerSet) -> ShapePrior:
        """The pairs of PAIRS whose markers are both in markerset (none for other sets)."""
        names = set(markerset.names)
        rows = [p for p in PAIRS if p[0] in names and p[1] in names]
        return cls(len(markerset), np.array([markerset.index(p[0]) for p in rows], dtype=np.int64),
                   np.array([markerset.index(p[1]) for p in rows], dtype=np.int64),
                   np.array([p[2] for p in rows]), np.array([p[3] for p in rows]))

    def cost(self, points_mm: np.ndarray, labels: np.ndarray) -> float:
        """Shape cost of labels (N,) (-1 unlabeled) of points (N, 3) mm: the sum of capped
        squared z-scores of the labeled pairs' distances at the best-fitting scale (no unit).
        """
        where = np.full(self.n, -1)
        ok = np.flatnonzero(labels >= 0)
        where[labels[ok]] = ok
        pa, pb = where[self.a], where[self.b]
        both = (pa >= 0) & (pb >= 0)
        if not both.any():
            return 0.0
        d = np.linalg.norm(points_mm[pa[both]] - points_mm[pb[both]], axis=1)
        mean, w = self.mean[both], self.sd[both] ** -2.0
        scale = float((w * d * mean).sum() / (w * mean * mean).sum())
        z2 = ((d / max(scale, 1e-9) - mean) / self.sd[both]) ** 2
        return float(np.minimum(z2, Z2_CAP).sum())
