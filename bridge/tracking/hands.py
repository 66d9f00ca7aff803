"""Split one unlabeled cloud (N, 3) mm into hands, and tell a left hand from a right one.

Hands already tracked claim the points within ``track_gate_mm`` of their markers (predicted or
last seen); one that claims fewer than ``min_points`` is searched for again like a new hand.
The remaining points are grouped by single linkage: two points within ``link_mm`` are in the
same group (within one han2018 hand the longest link needed is 58 mm; two hands closer than
that would merge, so a group with far more points than one hand is cut in two by 2-means).
The largest groups of at least ``min_points`` are the hands; the other groups (a fingertip
whose neighbours are occluded) join the nearest hand within ``attach_mm``; the rest (far
ghosts) join none.

Why not the back-of-hand triads: on han2018 User 4 the best triad candidate among one hand's 19
markers is the real triad in only 13-19 % of frames (many finger triangles match the template
within the 2.5 mm side noise), and its chirality is then right by chance only.

Side of a new hand: with one hand configured, that one; with two and one tracked, the other;
with two new (or one new and both lost), from the hand's shape when the splitter has a side
function (``Labeler.sides_of``: labeled as a right and as a left hand, the better fit wins; 100 %
right on 155 User 4 frames) and the shape is clear; else the group further along
``left_direction`` (tracker frame, unit-free; default -x) is the left hand; a single new group
with both hands lost is the side whose last seen position is nearest, or by the sign of its
centroid along ``left_direction`` if none was seen yet.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial.distance import cdist

from ..errors import TrackerConfigError

try:
    from . import _shape_kernel
except ImportError:  # built by pip install; absent in a bare source tree or without a compiler
    _shape_kernel = None

SIDES = ("left", "right")


@dataclass(frozen=True)
class SplitConfig:
    """How to split a cloud into hands (lengths in mm).

    sides: the hands expected, one or two distinct of "left"/"right", in hand order.
    track_gate_mm: a point joins a tracked hand only within this distance of one of its markers.
    jump_mm: a tracked hand most of whose markers are farther than this from every point, and
    most of whose points (those within the track gate) are farther than this from every one
    of its markers, jumped (a replay's loop, a glove back in the volume): it claims nothing
    by its track and is found again as a new hand, which ``SceneTracker`` relabels from
    scratch (half the markers hidden is no jump: the points left are where the track says).
    Demo replay with bursts, 2400 frames: the CNN on 2.04 -> 1.75 % of two-hand frames (a
    partial relabel from the few labels the gate still carried, whose velocities cost a
    second CNN frame) and 2.00 -> 1.71 % of one-hand frames; two-hand frames right 99.12 ->
    99.33 % (the old track had given the left PinkyTip to the right hand).
    link_mm: single-linkage distance that groups the points of one hand.
    attach_mm: a group too small to be a hand joins the nearest hand within this distance.
    min_points: a new hand needs at least this many points.
    max_points: a group with more points than this is two hands touching (cut by 2-means).
    left_direction: (3,) direction in the tracker frame towards the subject's left.
    side_from: "geometry": a new hand's side comes from its shape (the labeler labels it as a
    right and as a left hand and keeps the better fit, ``Labeler.sides_of``) when the splitter
    has that function, the rules above deciding only where the shape is ambiguous (margin
    below ``min_side_margin``); "direction": from the rules above alone.
    """

    sides: tuple[str, ...] = ("right",)
    track_gate_mm: float = 60.0
    jump_mm: float = 18.0
    link_mm: float = 65.0
    attach_mm: float = 100.0
    min_points: int = 5
    max_points: int = 28
    left_direction: tuple[float, float, float] = (-1.0, 0.0, 0.0)
    side_from: str = "geometry"
    min_side_margin: float = 1.15

    def __post_init__(self) -> None:
        if not 1 <= len(self.sides) <= 2 or len(set(self.sides)) != len(self.sides) or any(
            s not in SIDES for s in self.sides
        ):
            raise TrackerConfigError(
                f"sides must be one or two distinct of {SIDES}, got {self.sides!r}"
            )
        for name in ("track_gate_mm", "jump_mm", "link_mm", "attach_mm"):
            if not getattr(self, name) > 0:
                raise TrackerConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not isinstance(self.min_points, int) or self.min_points < 3:
            raise TrackerConfigError(f"min_points must be an integer >= 3, got {self.min_points!r}")
        if not isinstance(self.max_points, int) or self.max_points < 2 * self.min_points:
            raise TrackerConfigError(
                f"max_points must be an integer >= 2 * min_points, got {self.max_points!r}"
            )
        if self.side_from not in ("geometry", "direction"):
            raise TrackerConfigError(
                f"side_from must be 'geometry' or 'direction', got {self.side_from!r}"
            )
        d = np.asarray(self.left_direction, dtype=float)
        if d.shape != (3,) or not np.isfinite(d).all() or not np.linalg.norm(d) > 0:
            raise TrackerConfigError(
                f"left_direction must be a non-zero 3-vector, got {self.left_direction!r}"
            )


SideFn = Callable[[list[np.ndarray]], list[tuple[str, float]]]
"""A hand's side from its points (N, 3) mm: (side, margin >= 1; larger is surer)."""
LastSeen = dict[str, np.ndarray] | Callable[[], dict[str, np.ndarray]]
"""Where each hand was last seen, (3,) mm by side, or a function that says it."""


class HandCluster(NamedTuple):
    """The points of one hand: indices into the cloud; ``new`` when not from tracking."""

    side: str
    indices: np.ndarray
    new: bool


def side_score(points: np.ndarray, triad: tuple[int, int, int], members: np.ndarray) -> float:
    """Chirality of labeled markers: triad normal . (members centroid - triad centroid), mm.

    triad: the indices of the labeled back-of-hand markers in marker-set order. Positive on a
    han19 right hand in 99.9 % of han2018 User 4 frames, negative on a left hand (a mirror
    image). Only meaningful once the triad is labeled.
    """
    p0, p1, p2 = points[list(triad)]
    normal = np.cross(p1 - p0, p2 - p0)
    norm = float(np.linalg.norm(normal))
    if norm == 0.0 or len(members) == 0:
        return 0.0
    centre = points[members].mean(axis=0) - (p0 + p1 + p2) / 3.0
    return float(normal @ centre) / norm


def side_from_triad(
    points: np.ndarray, triad: tuple[int, int, int], members: np.ndarray, right_sign: int = 1
) -> str:
    """"right" or "left" from the chirality of labeled markers (see ``side_score``)."""
    return "right" if side_score(points, triad, members) * right_sign >= 0 else "left"


def _nearest(points: np.ndarray, anchors: list[np.ndarray]
             ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """For each point: index of the anchor set with the nearest anchor (-1: none), and that
    distance; for each anchor set, each finite anchor's distance to the nearest point (mm).
    Anchor rows with a non-finite coordinate are left out.

    Compiled (``_shape_kernel.nearest_sets``, the same numbers) when built; else one distance
    table for all the sets (a single cdist: its per-call checks cost more than the distances
    at this size).
    """
    if _shape_kernel is not None:
        return _shape_kernel.nearest_sets(points, anchors)
    anchors = [a[np.isfinite(a).all(axis=1)] for a in anchors]
    best = np.full(len(points), np.inf)
    which = np.full(len(points), -1, dtype=np.int64)
    ends = np.cumsum([len(a) for a in anchors])
    d_all = (cdist(points, np.concatenate(anchors)) if len(points) and len(ends) and ends[-1]
             else None)
    to_points = []
    for h, a in enumerate(anchors):
        if len(a) == 0:
            to_points.append(np.empty(0))
            continue
        if d_all is None:
            to_points.append(np.full(len(a), np.inf))
            continue
        block = d_all[:, ends[h] - len(a): ends[h]]
        d = block.min(axis=1)
        to_points.append(block.min(axis=0))
        closer = d < best
        best[closer], which[closer] = d[closer], h
    return which, best, to_points


def components(adjacent: np.ndarray) -> np.ndarray:
    """(N,) the component of each node of a symmetric (N, N) bool adjacency, numbered in the
    order of each component's first node (scipy.sparse.csgraph.connected_components' labels).

    By breadth-first growth on the dense matrix: the demo's two hands (38 points) in 60 us,
    against 290 us for scipy's, whose conversion to a sparse graph dominates at this size.
    """
    n = len(adjacent)
    comp = np.full(n, -1, dtype=np.int64)
    label = 0
    for start in range(n):
        if comp[start] >= 0:
            continue
        reach = adjacent[start].copy()
        reach[start] = True
        while True:
            grown = adjacent[reach].any(axis=0)
            grown |= reach
            if np.count_nonzero(grown) == np.count_nonzero(reach):
                break
            reach = grown
        comp[reach] = label
        label += 1
    return comp


def _two_means(points: np.ndarray, iterations: int = 10) -> np.ndarray:
    """(N,) 0/1: a 2-means cut of points, seeded by the two points farthest apart."""
    d = cdist(points, points, "sqeuclidean")
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    centres = points[[i, j]].astype(float)
    part = np.zeros(len(points), dtype=np.int64)
    for _ in range(iterations):
        dist = ((points[:, None, :] - centres[None]) ** 2).sum(axis=-1)
        part = np.argmin(dist, axis=1)
        if part.min() == part.max():
            break
        centres = np.stack([points[part == k].mean(axis=0) for k in (0, 1)])
    return part


class HandSplitter:
    """Divides clouds into the configured hands (see the module docstring)."""

    def __init__(self, config: SplitConfig | None = None,
                 side_fn: SideFn | None = None) -> None:
        """side_fn: clouds [(N, 3) mm] -> [(side, margin)], e.g. ``Labeler.sides_of``; used for new
        hands when ``config.side_from == "geometry"``.
        """
        self.config = config or SplitConfig()
        self.side_fn = side_fn if self.config.side_from == "geometry" else None
        d = np.asarray(self.config.left_direction, dtype=float)
        self._left = d / np.linalg.norm(d)

    def split(
        self,
        points: np.ndarray,
        anchors: dict[str, np.ndarray] | None = None,
        last_seen: LastSeen | None = None,
    ) -> dict[str, HandCluster]:
        """Hands in points (N, 3) mm, finite.

        anchors: for each tracked side, marker positions (K, 3) mm of that hand (predicted or
        last seen; NaN rows ignored). last_seen: for sides not tracked, where the hand was last
        seen (3,) mm, to tell sides apart; or a function giving that dict, called only in a
        frame where some hand must be found again. Returns a cluster per side found; sides not
        found are absent (that hand is lost this frame).
        """
        cfg = self.config
        anchors = anchors or {}
        tracked = [s for s in cfg.sides if s in anchors]
        out: dict[str, HandCluster] = {}
        owner = np.full(len(points), -1, dtype=np.int64)
        if tracked:
            which, dist, to_points = _nearest(points, [anchors[s] for s in tracked])
            near = dist <= cfg.track_gate_mm
            owner[near] = which[near]
            for h, side in enumerate(tracked):
                if not len(to_points[h]):  # no finite anchor: not tracked
                    continue
                mine = (owner == h).nonzero()[0]
                jumped = (2 * np.count_nonzero(to_points[h] > cfg.jump_mm) > len(to_points[h])
                          and 2 * np.count_nonzero(dist[mine] > cfg.jump_mm) > len(mine))
                if len(mine) >= cfg.min_points and not jumped:
                    out[side] = HandCluster(side, mine, False)
                else:  # the hand jumped away from its track: find it again this frame
                    owner[mine] = -1
        lost = [s for s in cfg.sides if s not in out]
        free = (owner < 0).nonzero()[0]
        if lost and len(free) >= cfg.min_points:
            groups = self._groups(points[free], len(lost))
            seen = last_seen() if callable(last_seen) else last_seen
            sides = self._sides(points[free], groups, lost, seen or {})
            for g, side in zip(groups, sides, strict=True):
                if side is not None:
                    out[side] = HandCluster(side, free[g], True)
        return out

    def _groups(self, pts: np.ndarray, wanted: int) -> list[np.ndarray]:
        """Up to `wanted` hands among pts, as index arrays, largest first."""
        cfg = self.config
        d2 = cdist(pts, pts, "sqeuclidean")
        comp = components(d2 <= cfg.link_mm**2)
        members = [np.flatnonzero(comp == c) for c in range(comp.max() + 1)]
        members.sort(key=len, reverse=True)
        if wanted == 2 and len(members[0]) > cfg.max_points and (
            len(members) < 2 or len(members[1]) < cfg.min_points
        ):
            part = _two_means(pts[members[0]])
            members = [members[0][part == 0], members[0][part == 1], *members[1:]]
            members.sort(key=len, reverse=True)
        n_hands = sum(len(m) >= cfg.min_points for m in members[:wanted])
        hands, small = members[:n_hands], members[n_hands:]
        if not hands:
            return []
        rest = np.concatenate(small) if small else np.empty(0, dtype=np.int64)
        while len(rest):  # attach in passes: a group may reach a hand through another one
            which, dist, _ = _nearest(pts[rest], [pts[h] for h in hands])
            near = dist <= cfg.attach_mm
            if not near.any():
                break
            hands = [np.concatenate([h, rest[near & (which == k)]]) for k, h in enumerate(hands)]
            rest = rest[~near]
        return hands

    def _sides_by_shape(self, pts: np.ndarray, groups: list[np.ndarray]) -> list[str] | None:
        """Sides of one or two new groups from their shape, or None where it is ambiguous."""
        if self.side_fn is None or len(groups) > 2:
            return None
        calls = self.side_fn([pts[g] for g in groups])
        best = max(range(len(calls)), key=lambda k: calls[k][1])
        side, margin = calls[best]
        if margin < self.config.min_side_margin:
            return None
        other = "left" if side == "right" else "right"
        return [side if k == best else other for k in range(len(groups))]

    def _sides(
        self, pts: np.ndarray, groups: list[np.ndarray], lost: list[str],
        last_seen: dict[str, np.ndarray],
    ) -> list[str | None]:
        """A side for each new group (None: no side left for it)."""
        if not groups:
            return []
        if len(lost) == 1:
            return [lost[0]] + [None] * (len(groups) - 1)
        by_shape = self._sides_by_shape(pts, groups)
        if by_shape is not None:
            return by_shape
        centres = [pts[g].mean(axis=0) for g in groups]
        along = [float(c @ self._left) for c in centres]
        if len(groups) == 2:
            return ["left", "right"] if along[0] >= along[1] else ["right", "left"]
        seen = {
            s: np.asarray(p) for s, p in last_seen.items() if s in lost and np.isfinite(p).all()
        }
        if seen:
            side = min(seen, key=lambda s: float(np.linalg.norm(centres[0] - seen[s])))
            return [side]
        return ["left" if along[0] >= 0 else "right"]
