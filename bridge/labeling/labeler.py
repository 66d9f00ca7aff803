"""The Labeler: one interface for RPA, PCA, PalmP and Multi-n (see bridge.labeling).

Points are in mm in the tracker's right-handed frame. A left hand is mirrored (x -> -x) into a
right hand first: the networks are trained on right hands only (left ones mirrored).

Every method renders its views of a cloud into one batch, runs one inference per network and
matches each view's prediction to the points (bridge.labeling.matching):

- rpa: the view of largest spread among 10 random axes (random network);
- pca: the canonical PCA view (PCA network);
- multi: n views along directions spread over the sphere (random network), default n = 20,
  fused by a cost-weighted vote of all views (bridge.labeling.fusion; ``multi_fusion="cost"``
  keeps the paper's single view of lowest cost instead);
- palmp: with the three triad markers among the known labels (a tracked hand), the PalmP
  view is built on them directly. Otherwise the PCA view runs first; the points nearest to
  where it predicts the three triad markers, if they pass the side-length check
  (bridge.labeling.triad; the geometric triangle search when they do not), give the PalmP
  view (PalmP network); the lower cost of the two views wins. A triad marker farther than
  triad_seen_mm from its predicted place (occluded, or a ghost taken for it): Multi runs too
  and every view votes (not when labels are known: a tracked hand's partial relabel, where
  the known labels fix most points and Multi's ~5 ms bought nothing: 99.12 % of two-hand
  demo frames right with bursts either way, ``bridge.evaluation.frame_cost``); with two
  triad markers seen, the third is placed from the triad's side lengths (nearest to the PCA
  view's guess) for the PalmP view. No triad: PCA and Multi vote. More points than markers:
  PalmP runs again on the points its first labeling kept (ghosts out) and on those with an
  unlabeled point exchanged for its nearest kept one; the lowest matching cost plus shape cost
  (bridge.labeling.shape) wins.

The views' inputs are ``image.depth_images`` of ``projection`` frames, exactly as in training
(bridge.train.dataset), so the networks see at run time the images they learnt on.

A new hand's side test (``side_of``; ``sides_of`` tests all new hands in one batch) runs the
PCA view a PalmP search on the same points starts from; the last few such views are kept and
a PalmP search takes its own once (the bridge's frame where both demo hands are found again:
8 -> 6 views and 7.2 -> 5.4-5.8 ms in process with ``sides_of``; the same frames right on the
demo replay, User 4 capture2 and with ghosts). PCA's and PalmP's int8 layers scale their
activations per call, so a view's costs move by a few per cent with the batch it ran in.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..errors import InvalidFrame, ModelError
from ..markerset import MarkerSet, default_markerset
from . import image
from .corruption import mirror_x
from .fusion import View, vote
from .matching import DEFAULT_GATE_RADII, assign, distances_mm, hand_radius_mm, view_sqdist
from .model import DEFAULT_MODELS, LabelModel
from .projection import palm_frames, pca_frames, rpa_frame, sphere_directions, view_frames
from .shape import ShapePrior
from .triad import DEFAULT_TOL_MM, find_triads, triangle_errors

METHODS = ("rpa", "pca", "palmp", "multi")
MIN_POINTS = 4
MAX_POINTS = 64
"""A hand cloud with more points is rejected (InvalidFrame): split hands before labeling."""


SHAPE_WEIGHT = 0.012
"""Shape cost (bridge.labeling.shape) per gate^2 of matching cost where the ghost pass picks a
labeling. 1500 User 4 frames, 2 ghosts, seeds 0 / 1, % markers: 0.006: 97.45 / 97.36, 0.012:
97.49 / 97.41, 0.025: 97.50 / 97.40."""
MAX_EXCHANGES = 2
"""Most unlabeled points the ghost pass tries in place of their nearest labeled point (each a
PalmP run). 4 ghosts, 1500 User 4 frames: 2 exchanges 92.68 % markers in 3.5 ms a frame,
4 exchanges 93.09 % in 7.8 ms."""


PCA_VIEWS_KEPT = 4
"""PCA views remembered for a PalmP search on the same points (two hands, each side tried)."""


class LabelResult(NamedTuple):
    """labels (N,): marker-set index per input point, -1 unlabeled (ghost, gated, non-finite);
    cost_mm2: total matching cost of the chosen view; method: what produced the labels.
    """

    labels: np.ndarray
    cost_mm2: float
    method: str


@dataclass
class _Cloud:
    points: np.ndarray  # (n, 3) mm, finite, right-handed (mirrored if left)
    rows: np.ndarray  # indices of these points in the caller's array
    known: np.ndarray | None
    gate_mm: float  # matching gate of this cloud's views, mm
    views: list[tuple[str, View]] = field(default_factory=list)  # (method, its matching)
    best: LabelResult | None = None
    predicted: np.ndarray | None = None  # (M, 3) mm: marker positions the PCA view predicts
    triad_doubtful: bool = False  # PalmP: a triad marker is far from where PCA predicts it
    fuse: bool = False  # PalmP: Multi ran too, so every view votes

    def keep_lowest(self) -> None:
        """The result: the view of lowest matching cost."""
        method, v = min(self.views, key=lambda mv: mv[1].cost_mm2)
        self.best = LabelResult(v.labels, v.cost_mm2, method)

    def keep_vote(self) -> None:
        """The result: every view's weighted vote (bridge.labeling.fusion), as Multi."""
        fused = vote([v for _, v in self.views], self.gate_mm, self.known)
        self.best = LabelResult(fused.labels, fused.cost_mm2, "multi")


def _ghost_free_subsets(c: _Cloud) -> list[np.ndarray]:
    """Indices of c's points to label again: those its labeling kept and, for each of up to
    MAX_EXCHANGES unlabeled points (nearest to a kept one first), the kept ones with that
    nearest one exchanged for it.
    """
    keep = np.flatnonzero(c.best.labels >= 0)
    left = np.flatnonzero(c.best.labels < 0)
    diff = c.points[left, None] - c.points[None, keep]
    d2 = np.einsum("ukx,ukx->uk", diff, diff)  # (unlabeled, kept) mm^2
    nearest = d2.argmin(axis=1)
    subsets = [keep]
    for u in np.argsort(d2[np.arange(len(left)), nearest])[:MAX_EXCHANGES]:
        exchanged = keep.copy()
        exchanged[nearest[u]] = left[u]
        subsets.append(exchanged)
    return subsets


@dataclass
class StageTimes:
    """Accumulated wall time per labeling stage, nanoseconds (reset by the caller)."""

    image_ns: int = 0
    inference_ns: int = 0
    matching_ns: int = 0
    triad_ns: int = 0
    views: int = 0

    def reset(self) -> None:
        """Zero every counter."""
        self.image_ns = self.inference_ns = self.matching_ns = self.triad_ns = self.views = 0


class Labeler:
    """Labels unlabeled hand clouds with the shipped (or given) networks."""

    def __init__(
        self,
        models: dict[str, LabelModel],
        markerset: MarkerSet | None = None,
        gate_radii: float = DEFAULT_GATE_RADII,
        multi_views: int = 20,
        rpa_axes: int = 10,
        triad_tol_mm: float = DEFAULT_TOL_MM,
        triad_hypotheses: int = 1,
        triad_sides_mm: tuple[float, float, float] | None = None,
        triad_seen_mm: float | None = 20.0,
        multi_fusion: str = "vote",
        triad_estimate: bool = True,
        ghost_pass: bool = True,
        seed: int = 0,
    ) -> None:
        """models: {"rpa", "pca", "palmp"} -> LabelModel. gate_radii: matching gate
        in hand radii (bridge.labeling.matching.hand_radius_mm of each cloud).
        multi_views / rpa_axes: views of Multi-n and random axes of RPA. triad_tol_mm and
        triad_sides_mm: the triad check (default sides: the marker set's; pass a user's
        calibrated ones). triad_hypotheses: PalmP views tried at most. triad_seen_mm: when a
        triad marker has no point this close to where the PCA view predicts it, Multi
        competes with the PalmP view (None: never). multi_fusion: "vote" (all views) or
        "cost" (the paper's cheapest view). triad_estimate: PalmP with two triad markers seen
        places the third. ghost_pass: PalmP on more points than markers labels the points it
        kept once more.
        """
        self.markerset = markerset or default_markerset()
        for m in models.values():
            if m.card.n_markers != len(self.markerset) or m.card.markerset != self.markerset.name:
                raise ModelError(
                    f"model {m.path} is for marker set {m.card.markerset!r} "
                    f"({m.card.n_markers} markers), not {self.markerset.name!r}"
                )
        self.models = models
        self.gate_radii = gate_radii
        self.multi_directions = sphere_directions(multi_views)
        self.rpa_axes = rpa_axes
        self.triad_tol_mm = triad_tol_mm
        self.triad_hypotheses = triad_hypotheses
        self.triad_sides_mm = tuple(triad_sides_mm or self.markerset.triad_sides_mm)
        self.triad_seen_mm = triad_seen_mm
        if multi_fusion not in ("vote", "cost"):
            raise ValueError(f"multi_fusion must be 'vote' or 'cost', got {multi_fusion!r}")
        self.multi_fusion = multi_fusion
        self.triad_estimate = triad_estimate
        self.ghost_pass = ghost_pass
        self.shape = ShapePrior.of(self.markerset)
        self.rng = np.random.default_rng(seed)
        self.times = StageTimes()
        # PCA views of the last clouds labeled without known labels, by their points (mm,
        # mirrored for a left hand): {points bytes: (view, predicted markers (M, 3) mm)}
        self._pca_views: dict[bytes, tuple[View, np.ndarray]] = {}

    @classmethod
    def from_models(cls, models_dir: str | Path = DEFAULT_MODELS, threads: int = 1,
                    **kwargs) -> Labeler:
        """Load ``rpa``, ``pca`` and ``palmp`` networks from a folder of ONNX files + cards."""
        models_dir = Path(models_dir)
        kinds = {"rpa": "rpa", "pca": "pca", "palmp": "palmp"}
        missing = [k for k in kinds if not (models_dir / f"{k}.onnx").exists()]
        if missing:
            raise ModelError(f"{models_dir}: missing models {missing} (train with "
                             "`handbridge train`, see models/README.md)")
        return cls({k: LabelModel(models_dir / f"{f}.onnx", threads) for k, f in kinds.items()},
                   **kwargs)

    # -- public ---------------------------------------------------------------------------
    def label(self, points_mm: np.ndarray, method: str = "palmp", side: str = "right",
              known: np.ndarray | None = None) -> LabelResult:
        """Label one hand cloud (N, 3) mm; see the module docstring for the methods."""
        return self.label_many([points_mm], method, [side], [known])[0]

    def label_many(self, clouds: list[np.ndarray], method: str = "palmp",
                   sides: list[str] | None = None,
                   known: list[np.ndarray | None] | None = None) -> list[LabelResult]:
        """Label several hand clouds with one batched inference per network."""
        if method not in METHODS:
            raise ValueError(f"unknown labeling method {method!r}; known: {METHODS}")
        sides = sides or ["right"] * len(clouds)
        known = known or [None] * len(clouds)
        prepared = [self._prepare(c, s, k) for c, s, k in zip(clouds, sides, known)]
        self._run(method, [c for c in prepared if len(c.points) >= MIN_POINTS])
        if method == "palmp" and self.ghost_pass:
            self._without_ghosts(prepared)
        return [self._result(c, len(p)) for c, p in zip(prepared, clouds)]

    def _run(self, method: str, work: list[_Cloud]) -> None:
        """Label every cloud of work with method (sets each cloud's ``best``)."""
        if method == "rpa":
            self._views(work, "rpa", [self._rpa_frame(c.points)[None] for c in work], "rpa")
        elif method == "pca":  # a view the side test kept is reused (no known labels), and kept
            fresh = [c for c in work if c.known is not None or not self._cached_pca(c, keep=True)]
            self._views(fresh, "pca", [pca_frames(c.points[None]) for c in fresh], "pca")
        elif method == "multi":
            self._multi(work)
            for c in work:
                c.fuse = True
        else:
            self._palmp(work)
        for c in work:
            if c.fuse and self.multi_fusion == "vote":
                c.keep_vote()
            else:
                c.keep_lowest()

    def _without_ghosts(self, prepared: list[_Cloud]) -> None:
        """PalmP again on ghost-free subsets of the points (_ghost_free_subsets), for clouds
        with more points than markers and no known labels; the most plausible labeling stays
        (in place in prepared; _implausibility).

        The points left unlabeled are likely ghosts; without them the PCA frame, the triad
        search and the images see a cleaner hand (User 4, 2 ghosts: 95.7 -> 96.7 % markers).
        A ghost the first labeling took instead of a nearby marker is one exchange away, and
        the shape cost tells the hands apart where the matching cost does not. 1500 User 4
        frames with 2 ghosts, seeds 0 / 1, % markers: kept points, lower cost 96.98 / 96.85;
        with the shape cost 97.06 / 96.98; with the exchanges 97.17 / 97.03; both 97.49 /
        97.41 (2.0 -> 3.3 ms a frame). 4 ghosts: 91.32 -> 92.68 %.
        """
        m = len(self.markerset)
        again = [i for i, c in enumerate(prepared) if c.best is not None and c.known is None
                 and len(c.points) > m and (c.best.labels >= 0).sum() >= MIN_POINTS]
        if not again:
            return
        subs, owner = [], []
        for i in again:
            c = prepared[i]
            for keep in _ghost_free_subsets(c):
                subs.append(_Cloud(c.points[keep], c.rows[keep], None, c.gate_mm))
                owner.append(i)
        self._run("palmp", subs)
        score = {i: self._implausibility(prepared[i]) for i in again}
        for i, sub in zip(owner, subs):
            if (s := self._implausibility(sub)) < score[i]:
                prepared[i], score[i] = sub, s

    def _implausibility(self, c: _Cloud) -> float:
        """How unlikely c's labeling is (no unit): its matching cost in gates^2 plus
        SHAPE_WEIGHT times its shape cost (bridge.labeling.shape).
        """
        return (c.best.cost_mm2 / c.gate_mm**2
                + SHAPE_WEIGHT * self.shape.cost(c.points, c.best.labels))

    def side_of(self, points_mm: np.ndarray, method: str = "pca") -> tuple[str, float]:
        """Which hand a cloud (N, 3) mm is, from geometry alone: the cloud is labeled as a
        right hand and as a left hand (mirrored) in one batch and the side whose labeling fits
        better wins. Returns (side, margin): margin = worse / better RMS matching distance,
        1.0 when undecided (fewer than MIN_POINTS points).
        """
        return self.sides_of([points_mm], method)[0]

    def sides_of(self, clouds: list[np.ndarray], method: str = "pca") -> list[tuple[str, float]]:
        """``side_of`` for several clouds in one batch (one inference for all of them)."""
        both = [c for c in clouds for _ in range(2)]
        results = self.label_many(both, method, ["right", "left"] * len(clouds))
        return [self._side(right, left) for right, left in zip(results[::2], results[1::2])]

    @staticmethod
    def _side(right: LabelResult, left: LabelResult) -> tuple[str, float]:
        """(side, margin) from a cloud's labelings as a right and as a left hand."""
        n = max(int((right.labels >= 0).sum()), 1)
        rms_r, rms_l = np.sqrt(right.cost_mm2 / n), np.sqrt(left.cost_mm2 / n)
        if not (np.isfinite(rms_r) and np.isfinite(rms_l)):
            return "right", 1.0
        side = "right" if rms_r <= rms_l else "left"
        return side, float(max(rms_r, rms_l) / max(min(rms_r, rms_l), 1e-9))

    # -- stages ---------------------------------------------------------------------------
    def _multi(self, clouds: list[_Cloud]) -> None:
        n = len(self.multi_directions)
        frames = [view_frames(np.broadcast_to(c.points, (n,) + c.points.shape),
                              self.multi_directions) for c in clouds]
        self._views(clouds, "rpa", frames, "multi")

    def _palmp(self, clouds: list[_Cloud]) -> None:
        tri = self.markerset.triad_indices
        known = [self._known_triad(c, tri) for c in clouds]
        search = [c for c, k in zip(clouds, known) if k is None and not self._cached_pca(c)]
        self._views(search, "pca", [pca_frames(c.points[None]) for c in search], "pca",
                    keep_prediction=True)
        frames, fallback = [], []
        t0 = time.perf_counter_ns()
        for c, k in zip(clouds, known):
            hyps = self._triad_hypotheses(c, tri) if k is None else [(c.points[k], c.points)]
            f = None
            if len(hyps) == 1:
                f = palm_frames(hyps[0][1][None], hyps[0][0][None])
            elif hyps:
                f = np.concatenate([palm_frames(p[None], t[None]) for t, p in hyps])
            if f is not None:  # a degenerate triangle (duplicate points) has no frame
                f = f[np.isfinite(f).all(axis=(1, 2))]
            if f is not None and len(f):
                frames.append(f)
            else:
                frames.append(None)
                fallback.append(c)
        self.times.triad_ns += time.perf_counter_ns() - t0
        with_triad = [(c, f) for c, f in zip(clouds, frames) if f is not None]
        self._views([c for c, _ in with_triad], "palmp", [f for _, f in with_triad], "palmp")
        fallback += [c for c, _ in with_triad if c.triad_doubtful and c.known is None]
        self._multi(fallback)
        for c in fallback:
            c.fuse = True

    def _known_triad(self, c: _Cloud, tri: tuple[int, int, int]) -> np.ndarray | None:
        """Indices (3,) of c's points that carry the three triad labels when every one is
        known (a tracked hand), or when two are and exactly one point without a known label
        completes their triangle (side lengths within triad_tol_mm); else None. With them
        PalmP needs no PCA view and no search.
        """
        if c.known is None:
            return None
        where = np.full(max(tri) + 1, -1)
        has = np.flatnonzero(c.known >= 0)
        lab = c.known[has]
        sel = lab <= max(tri)
        where[lab[sel]] = has[sel]
        idx = where[list(tri)]
        if (idx >= 0).all():
            return idx
        free = np.flatnonzero(c.known < 0)
        if (idx >= 0).sum() != 2 or not len(free):
            return None
        missing = int(np.flatnonzero(idx < 0)[0])
        tris = np.repeat(c.points[np.maximum(idx, 0)][None], len(free), axis=0)  # (F, 3, 3)
        tris[:, missing] = c.points[free]
        fits = np.flatnonzero(self._triad_errors(tris) <= self.triad_tol_mm)
        if len(fits) != 1:
            return None
        idx[missing] = free[fits[0]]
        return idx

    def _triad_hypotheses(self, c: _Cloud, tri: tuple[int, int, int]
                          ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Triads worth a PalmP view, most plausible first, at most ``triad_hypotheses``, as
        (triad points (3, 3) mm, the points that orient the frame (n, 3) mm).

        Where one of the three triad markers has no point within triad_seen_mm of where the
        PCA view predicts it (occluded) and triad_estimate is on, the seen ones with the third
        placed from the triad's side lengths come first; then the points nearest to the
        predicted places; where those fail the side-length check, combinations of the two
        nearest points to each; where none passes, the best geometric triangle match
        (bridge.labeling.triad). The search stops once it has enough hypotheses.
        """
        d = self._triad_distances(c, tri)
        hyps: list[tuple[np.ndarray, np.ndarray]] = []
        if d is not None:
            first = d.argmin(axis=1)
            near = d[[0, 1, 2], first]
            # a triad marker is not where the PCA view expects it: occluded, or a ghost nearby
            c.triad_doubtful = self.triad_seen_mm is not None and near.max() > self.triad_seen_mm
            seen = near <= self.triad_seen_mm if c.triad_doubtful else None
            if (seen is not None and self.triad_estimate and seen.sum() == 2
                    and len(set(first[seen].tolist())) == 2):
                est = c.points[first].copy()
                missing = int(np.flatnonzero(~seen)[0])
                est[missing] = self._third_triad_marker(est, missing, c.predicted[tri[missing]])
                hyps.append((est, np.concatenate([c.points, est[[missing]]])))
        if len(hyps) < self.triad_hypotheses:
            hyps += [(c.points[list(h)], c.points) for h in self._triad_indices(c, d)]
        return hyps[: self.triad_hypotheses]

    @staticmethod
    def _triad_distances(c: _Cloud, tri: tuple[int, int, int]) -> np.ndarray | None:
        """(3, n) mm from where the PCA view predicts each triad marker to every point."""
        if c.predicted is None or len(c.points) < 3:
            return None
        return distances_mm(c.predicted[list(tri)], c.points)

    def _triad_indices(self, c: _Cloud, d: np.ndarray | None) -> list[tuple[int, ...]]:
        """Point indices of triads among the points (see _triad_hypotheses); d: the
        distances of ``_triad_distances``.
        """
        hyps: list[tuple[int, ...]] = []
        if d is not None:
            first = d.argmin(axis=1)
            distinct = len(set(first.tolist())) == 3
            if distinct and self._triad_error(c.points[first]) <= self.triad_tol_mm:
                hyps.append(tuple(int(i) for i in first))
            if len(hyps) < self.triad_hypotheses:
                near = np.argsort(d, axis=1)[:, :2]
                combos = np.array(np.meshgrid(*near, indexing="ij")).reshape(3, -1).T
                combos = combos[(combos[:, 0] != combos[:, 1]) & (combos[:, 1] != combos[:, 2])
                                & (combos[:, 0] != combos[:, 2])]
                err = np.array([self._triad_error(c.points[k]) for k in combos])
                fit = d[0, combos[:, 0]] + d[1, combos[:, 1]] + d[2, combos[:, 2]]
                for k in np.argsort(fit + 3.0 * err):
                    h = tuple(int(i) for i in combos[k])
                    if err[k] <= self.triad_tol_mm and h not in hyps:
                        hyps.append(h)
        if not hyps:
            hyps = [m.indices for m in find_triads(c.points, self.triad_sides_mm, 1,
                                                   self.triad_tol_mm)]
        return hyps

    def _third_triad_marker(self, triad: np.ndarray, missing: int,
                            near: np.ndarray) -> np.ndarray:
        """Where the missing triad marker (0, 1 or 2) of triad (3, 3) mm must be, given the two
        seen ones and the triad's side lengths (scaled by the seen side): the point of the
        circle of such places nearest to ``near`` (the PCA view's prediction), mm.
        """
        a, b = [k for k in range(3) if k != missing]
        side = {(0, 1): 0, (1, 2): 1, (0, 2): 2}
        ab = triad[b] - triad[a]
        length = float(np.linalg.norm(ab))
        scale = length / self.triad_sides_mm[side[(a, b)]]
        ra = scale * self.triad_sides_mm[side[tuple(sorted((a, missing)))]]
        rb = scale * self.triad_sides_mm[side[tuple(sorted((b, missing)))]]
        if not length > 1e-6:  # the seen two coincide (duplicate points): no circle
            return np.asarray(near, dtype=np.float64)
        axis = ab / length
        x = (length**2 + ra**2 - rb**2) / (2.0 * length)
        centre = triad[a] + x * axis
        radius = np.sqrt(max(ra**2 - x**2, 0.0))
        off = near - centre
        off -= (off @ axis) * axis
        norm = float(np.linalg.norm(off))
        if norm < 1e-9:  # the prediction sits on the axis: any point of the circle
            off = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
            norm = float(np.linalg.norm(off))
        return centre + radius * off / norm

    def _triad_error(self, p: np.ndarray) -> float:
        """Worst side-length error (mm) of triangle p (3, 3) against the triad, best scale."""
        return float(self._triad_errors(p[None])[0])

    def _triad_errors(self, p: np.ndarray) -> np.ndarray:
        """(T,) worst side-length errors (mm) of triangles p (T, 3, 3), each at its best scale
        (0.75-1.35) of the triad's sides (``triad.triangle_errors``).
        """
        return triangle_errors(p, self.triad_sides_mm)

    def _remember_pca(self, c: _Cloud, view: View, predicted: np.ndarray) -> None:
        """Keep c's PCA view (no known labels) for a PalmP search on the same points: the
        side test (``side_of``) of a new hand runs the very view PalmP starts from.
        """
        self._pca_views[c.points.tobytes()] = (view, predicted)
        while len(self._pca_views) > PCA_VIEWS_KEPT:
            self._pca_views.pop(next(iter(self._pca_views)))

    def _cached_pca(self, c: _Cloud, keep: bool = False) -> bool:
        """Give c the PCA view remembered for its points, if any (whether it did); keep: leave
        it remembered (a PCA labeling, which a PalmP search on the same points may follow).
        """
        key = c.points.tobytes()
        hit = self._pca_views.get(key) if keep else self._pca_views.pop(key, None)
        if hit is None:
            return False
        view, c.predicted = hit
        c.views.append(("pca", view))
        return True

    def _rpa_frame(self, points: np.ndarray) -> np.ndarray:
        return rpa_frame(points, self.rng, self.rpa_axes)

    def _views(self, clouds: list[_Cloud], model: str, frames: list[np.ndarray],
               method: str, keep_prediction: bool = False) -> None:
        """Render every cloud through its frames, one inference, keep each cloud's best view
        (and, with keep_prediction, the marker positions that view predicts, mm).
        """
        if not clouds:
            return
        counts = [len(f) for f in frames]
        owner = np.repeat(np.arange(len(clouds)), counts)
        if len(clouds) == 1:
            pts = np.broadcast_to(clouds[0].points, (counts[0],) + clouds[0].points.shape)
        else:
            pts = np.full((sum(counts), max(len(c.points) for c in clouds), 3), np.nan)
            for i, c in enumerate(clouds):
                pts[owner == i, : len(c.points)] = c.points
        fr = np.concatenate(frames) if len(frames) > 1 else frames[0]
        t0 = time.perf_counter_ns()
        imgs, coords, norm = image.depth_images(pts, fr)
        t1 = time.perf_counter_ns()
        pred = self.models[model].predict(imgs)
        t2 = time.perf_counter_ns()
        remember = model == "pca" and all(len(f) == 1 for f in frames)  # one view a cloud
        world = (image.from_image_frame(pred, fr, norm) if keep_prediction or remember
                 else None)
        d2 = view_sqdist(coords, pred, norm.mm_per_unit())  # (views, points, markers) mm^2
        for v in range(len(fr)):
            c = clouds[owner[v]]
            n = len(c.points)
            m = assign(d2[v, :n], c.gate_mm, c.known)
            view = View(m.labels, m.cost_mm2, d2[v, :n])
            c.views.append((method, view))
            if keep_prediction:
                c.predicted = world[v]
            if remember and c.known is None:
                self._remember_pca(c, view, world[v])
        t3 = time.perf_counter_ns()
        self.times.image_ns += t1 - t0
        self.times.inference_ns += t2 - t1
        self.times.matching_ns += t3 - t2
        self.times.views += len(fr)

    # -- input / output -------------------------------------------------------------------
    def _prepare(self, points: np.ndarray, side: str, known: np.ndarray | None) -> _Cloud:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InvalidFrame(f"a hand cloud must have shape (N, 3), got {points.shape}")
        if len(points) > MAX_POINTS:
            raise InvalidFrame(f"{len(points)} points in one hand cloud (at most {MAX_POINTS}); "
                               "split the hands first")
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        rows = np.flatnonzero(np.isfinite(points).all(axis=1))
        pts = points[rows]
        if side == "left":
            pts = mirror_x(pts)
        if known is not None:
            known = np.asarray(known, dtype=np.int64)
            if known.shape != (len(points),):
                raise InvalidFrame(f"known must have shape ({len(points)},), got {known.shape}")
            known = known[rows]
            labels = known[known >= 0]
            if np.any(labels >= len(self.markerset)) or len(set(labels)) != len(labels):
                raise InvalidFrame(f"known labels must be distinct marker indices, got {labels}")
        return _Cloud(pts, rows, known, self.gate_radii * hand_radius_mm(pts))

    @staticmethod
    def _result(c: _Cloud, n: int) -> LabelResult:
        labels = np.full(n, -1, dtype=np.int64)
        if c.best is None:
            return LabelResult(labels, float("inf"), "none")
        labels[c.rows] = c.best.labels
        return LabelResult(labels, c.best.cost_mm2, c.best.method)
