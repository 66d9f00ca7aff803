"""Frame-to-frame marker labels for one hand: carry what is tracked, ask the CNN for the rest.

Every frame, each label seen in the previous frame is predicted forward at constant velocity
(times ``velocity_gain``, 1 by default) and matched to the new points by a minimum-cost
assignment (squared distance, mm^2) within a gate (mm), where a label may also stay unmatched at
the gate's cost. A short local search then swaps pairs of matched labels, or gives a label an
unmatched point instead of its own (a ghost nearer the prediction than the marker), where the
prediction alone is ambiguous and the hand's learnt shape (running mean and spread of the
distances between markers, mm) says the other labeling fits better. Points left unmatched
(markers that reappear or are new) are re-acquired from the last solved hand model where it puts
a free label near them; a new point far from every free label's modelled place is left out until
it persists (a ghost of one frame costs no CNN call); the rest go to the labeler with the
carried labels as ``known``; a hand with too few carried labels, a long time gap, or a labeling
that fails the plausibility check is labeled from scratch (and one that jumped is reset by
``SceneTracker`` first), first with the configured method and then with the retry method
("multi"); a hand with no tracked labels to keep first tries the cheap ``scratch_method``
("pca", whose view the side test of a new hand already ran) and keeps it when it passes the
check. A from-scratch labeling identical to the rejected tracked one is accepted: two
independent labelings agreeing outvote the check; so is one that agrees with it on every label
but those the shape test doubted. When every labeling fails, the partial relabel is tried
without the worst of its new labels, then the cheapest labeling without its worst-fitting
points; a hand's frame calls the CNN at most ``max_cnn_calls`` times. With
``defer_confirmation`` a rejected tracked labeling is returned at once and that relabel waits
for ``confirm()`` (after the frame is published); so is one rejected for the same finger shortly
after the CNN outvoted the check (``agreement_hold_s``). Positions are millimetres in the
tracker's right-handed frame; times nanoseconds.

The labeler and the plausibility check are passed in (any callables with the signatures below),
so the tracker knows nothing of ONNX or Pinocchio.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from functools import cache
from itertools import permutations
from typing import Any, NamedTuple, Protocol

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from ..errors import InvalidFrame, TrackerConfigError

try:
    from . import _shape_kernel
except ImportError:  # built by pip install; absent in a bare source tree or without a compiler
    _shape_kernel = None

SIDES = ("left", "right")
BACKENDS = ("auto", "compiled", "python")
"""TrackerConfig.backend: the compiled shape arithmetic when built (auto), always, or never."""
SHAPE_REFRESH = 8
"""Frames between recomputations of the shape weights used by the swap search."""
_BIG = 1e12
_NO_POINTS = np.empty((0, 3))


class LabelingLike(Protocol):
    """What a labeler returns: ``labels`` (N,) int (-1 unlabeled) and the ``method`` used."""

    labels: np.ndarray
    method: str


class LabelFn(Protocol):
    """``labeler.label``: points (N, 3) mm -> labels; ``known`` (N,) int keeps trusted labels."""

    def __call__(
        self, points_mm: np.ndarray, *, method: str, side: str, known: np.ndarray | None = None
    ) -> LabelingLike: ...


CheckFn = Callable[[np.ndarray], tuple[bool, float, Any]]
"""Plausibility check: labeled markers (M, 3) mm, NaN missing -> (plausible, cost, payload).

cost ranks labelings that all fail (e.g. the IK residual, mm): the cheapest is returned."""


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of one hand's tracker (lengths in mm, times in seconds).

    gate_mm: largest distance between a label's predicted position and the point it keeps,
    and the cost (squared) of leaving a label unmatched in the assignment.
    min_tracked: fewer carried labels than this and the hand counts as lost (full relabel).
    max_gap_s: a longer time between frames also counts as lost (the hand may have moved).
    method / retry_method: CNN methods for relabeling and for the retry after a failed check
    (no retry when the relabel already answered with retry_method: PalmP falls back to Multi's
    views when a triad marker is hidden, and Multi again cost 5 ms for nothing: 99.12 % of
    two-hand demo frames right with bursts either way, ``bridge.evaluation.frame_cost``).
    shape_weight_mm2: weight of the shape term (in squared spreads) against the prediction
    term (mm^2) when deciding a swap; 0 turns the swap search off. The same cost decides
    whether a label takes an unmatched point instead (demo replay with bursts and 2 ghosts a
    frame, when it came: of 176 ghosts carried in place of a seen marker, 91 remained, 4.5-11
    mm from it).
    swap_margin_mm2: only swaps (of two labels, or of a label's point for an unmatched one)
    that cost the prediction less than this are tried.
    shape_min_frames: frames a pair of markers must have been seen in before its distance
    counts; shape_std_range_mm: spreads are clipped below by the first value and pairs more
    variable than the second are ignored; shape_horizon: frames of the running average.
    suspect_z2: a carried label whose distances to the other labels are off the learnt shape by
    more than this mean squared z-score (z = deviation / spread) is doubted. With points to
    relabel (markers that reappear), it goes to the CNN with them; alone, it stays and the check
    judges it, and after a rejection the relabel (from scratch but for the sure anchors) is
    accepted when it agrees on every label tracking was sure of: one CNN call instead of two (a
    partial relabel, then the relabel after its rejection). A doubted anchor is not kept. With
    the jump test (``SplitConfig.jump_mm``), on User 4 capture2 (35 two-hand sequences with
    bursts, 12,814 frames, ``frame_cost --data``): the CNN on 5.32 -> 3.36 % of frames, 98.34 ->
    98.28 % right; demo replay, 2400 two-hand frames: a frame with a CNN call 3.36 -> 2.6-3.0 ms
    median, 99.12 -> 99.33 % right.
    ghost_gate_mm / ghost_recheck_frames: a point the CNN left unlabeled is not asked about
    again while it stays within the gate of where it was, for that many frames at most; the
    solved hand model may still re-acquire it (``reacquire_gate_mm``: a real marker the CNN
    or ``drop_worst`` took for a ghost), after the points that reappear, which take a label
    first (a real ghost next to a hidden marker's modelled place may then take that label
    and, when the check rejects it, cost a relabel the memory used to save). With that, User
    4 capture2 98.60 -> 98.77 % right (one hand 99.58 -> 99.59 %), 2 ghosts a frame 91.21 ->
    91.29 %, ghosts lasting up to 60 frames 81.92 -> 82.25 %, the demo replay 99.33 % either
    way (``frame_cost``, two hands, bursts). Asking the CNN again sooner (10 or 3 frames)
    gains nothing on capture2.
    min_points: a hand with fewer points that cannot be tracked is "too_few_markers" (the
    CNN is not asked). repair_markers: how many of the worst markers (by the check's marker
    errors) a rejected tracked labeling may permute before relabeling (0 or 1: no repair, the
    default: on the demo recording the IK fits a swapped curled pinky better than the true one,
    and the repair took 98.8 % of frames right down to 98.5 %).
    reacquire_gate_mm / reacquire_ratio: a point that reappears within the gate of where the
    last solved hand model puts a label not carried (the check's ``model_markers``, moved
    with the carried labels), and at least ratio times nearer to it than to any other
    label's place, takes that label without the CNN (gate 0: always ask the CNN). Demo
    replay with occlusion bursts, 2,400 two-hand frames: 85 frames called the CNN with a
    10 mm gate, 73 with 15 or 20 mm, and none of the re-acquired labelings was wrong.
    ghost_model_mm / ghost_persist_mm: a point left unmatched that is farther than
    ghost_model_mm from every free label's modelled place (the solved hand says no hidden
    marker is there) is left out, unlabeled and not shown to the CNN, unless it lies within
    ghost_persist_mm of such a point of the previous frame: then it persists, as a marker
    does, and the CNN is asked (ghost_model_mm 0: off; also off with reacquire_gate_mm 0,
    which turns the hand model's part off). Demo replay with bursts and the publisher's 2 ghosts a
    frame (new every frame), 2400 two-hand frames, with the unmatched search of the shape
    test: 68.2 -> 89.5 % right, the CNN on 65 -> 9.8 % of frames (20 mm: 91.5 %, 40 mm: 81.6
    %); without ghosts 99.33 % either way; User 4 capture2 with bursts (12,814 frames, no
    ghosts): 98.28 -> 98.19 % (a marker back from a long burst far from its modelled place waits
    a frame; 20 mm: 98.16 %, 40 mm: 98.24 %). Tried and not kept (2026-12-21, capture2 98.77 %
    with the test): waiting only while ghosts flicker (an unexplained point of the last 5 s
    vanished the frame after): capture2 98.81 %, but 2 ghosts lasting up to 60 frames call
    the CNN on 29.1 instead of 25.8 % of frames (the test off: 98.84 %, 2 ghosts a frame
    86.7 % right with the CNN on 51 %).
    drop_worst: when every labeling fails the check, the cheapest one is tried again with its
    worst-fitting point unlabeled, one point at a time up to this many (a ghost the CNN took
    for a hidden marker), before the frame counts as implausible (demo replay with bursts and
    the publisher's 2 ghosts a frame, 2400 frames: 66.2 -> 68.4 % right; 4: 67.7 %; no change
    without ghosts).
    max_cnn_calls: a hand's frame calls the CNN at most this many times (the partial relabel,
    the relabel from scratch, Multi). When every labeling fails, the partial relabel is first
    tried without the worst of the labels it gave (a ghost it took: the relabels from scratch
    see that ghost too), then the cheapest labeling goes through ``drop_worst``. Demo replay
    with bursts, 2400 two-hand frames, no cap and no such drop -> 2 calls and the drop: 2
    ghosts a frame 90.54 -> 91.25 % right and the in-process p99 of a frame about 8 -> 3.7 ms;
    lasting up to 60 frames 78.4 -> 84.5 %; without ghosts the demo 99.33 % either way,
    User 4 capture2 98.21 -> 98.23 % (1 call: 92.7 % with ghosts, but the demo 99.08 % and
    capture2 97.82 % without). Tried and not kept: one more CNN call without the worst-fitting
    point (+0.8 points with lasting ghosts, but their p99 7.9 -> 12.6 ms).
    max_cnn_calls_behind: the cap instead while the bridge is behind (``HandTracker.behind``:
    other frames wait in its queue): the retry is shed so that the bridge catches up rather
    than drop frames (max_cnn_calls: never shed).
    defer_confirmation: a tracked labeling (no new points for the CNN) that the check
    rejects is returned at once, marked ``deferred``, with the tracked state and the check's
    solve, and the relabel that confirms or corrects it runs in ``confirm()``: the service
    calls it after publishing the frame, and ``update`` calls it first if nobody did. The
    CNN leaves the frame's latency, and a correction reaches the next frame instead of this
    one. ``frame_cost`` (two hands, bursts), off -> on: frames with a CNN call in the frame
    1.75 -> 0.67 % and 99.33 -> 99.25 % right on the demo replay (before agreement_hold_s, which
    gives 0.92 % and 99.25 %); interpolated to 240 Hz
    1.71 -> 0.50 % and 99.46 -> 99.50 %; User 4 capture2 3.53 -> 1.98 % and 98.23 -> 97.90 %;
    with 2 ghosts a frame 91.25 -> 91.00 %; one hand 99.38 -> 99.29 %. Off by default: a
    labeling the check caught goes out for a frame (capture2 loses a third of a point; 0.42
    points, 98.77 -> 98.35 %, since the check's thumb-tip-PIP alternative and the ghost
    memory's re-acquire).
    agreement_hold_s: after the CNN agreed with a tracked labeling the check rejected (two
    labelings outvote the check: a pose the calibration fits badly, or a glitch of the
    tracker's reconstruction), a rejected tracked labeling whose worst-fitting marker is on
    the same finger (``HandTracker`` groups) goes out at once, for this long after the last
    agreement (tracker time), deferred as with ``defer_confirmation``: the CNN confirms it
    after the frame is published, and each confirmation that agrees renews the hold (0: off).
    One finger is held at a time (the last agreement's); none when the worst marker was an
    anchor (the relabel keeps those, so it could not disagree there); a gap or a reset ends
    it. Labels the shape test doubted may sit on other fingers (one glitched marker makes most
    labels doubted): they go out unchecked for that frame, as with ``defer_confirmation``.
    ``frame_cost`` (two hands, bursts), off -> 0.05 s, frames with a CNN call in the frame and
    frames right: the demo replay 1.75 -> 0.92 % and 99.33 -> 99.25 % (the fast pinky pass at
    frames 193-196 of each loop, where the IK fits the true labels 5-9 mm RMS; one hand 1.71 ->
    1.00 %, 99.21 -> 99.17 %; interpolated to 240 Hz 1.71 -> 0.58 %, 99.46 -> 99.44 %); User 4
    capture2 3.67 -> 3.47 %, 98.77 -> 98.76 % (one hand 2.23 -> 2.04 %, 99.59 -> 99.58 %); 2
    ghosts a frame 8.25 -> 7.79 %, 91.29 -> 91.17 %; ghosts lasting up to 60 frames 25.8 ->
    19.3 %, 82.25 -> 81.96 % (the CNN on 25.8 % of frames either way, in or after them). 0.1
    s: the same to 0.1 point. Tried and not kept: ending the hold when a confirmation
    disagrees (the same frames right, the demo's CNN in 1.33 % of frames); accepting the
    rejected labeling in the hold instead of deferring its check (the demo's CNN 0.75 %, but
    99.00 % right: tracking had cycled the pinky's labels); holding only when every doubted
    label is on the held finger too (the demo's CNN back to 1.75 %).
    scratch_method: a relabel from scratch (a new or lost hand: no tracked labels to keep)
    first takes this method's labeling and keeps it when the check passes; otherwise
    ``method`` and ``retry_method`` follow as before, within ``max_cnn_calls`` not counting
    this one (None: off). PCA's view of a new hand is the one its side test ran, which the
    labeler keeps, so where hands are found again this costs an IK check and no inference,
    and PalmP's triad search and view (and Multi's, for a hidden triad marker) are saved when
    it passes. Demo replay with bursts, two hands (``frame_cost``), None -> "pca": the frame
    where both hands are found again 5.9-6.1 -> 4.0-4.2 ms of work on the AMD EPYC VM (the
    fourth, with a hidden triad marker, 15-17 -> 4.2 ms), the PCA labeling kept in 14 of 16
    relabels from scratch; frames right 99.33 % either way (one hand 99.38 %, 240 Hz
    interpolated 99.46 %), with 2 ghosts a frame 91.25 -> 91.38 %, ghosts lasting up to 60
    frames 84.46 -> 84.71 %; User 4 capture2 98.23 -> 98.24 % (kept in 234 of 268).
    velocity_gain: the prediction's step, ``p + velocity_gain * v * dt`` with v the label's
    velocity over the last frame (1: constant velocity, the default). Marker jitter of a
    millimetre or more a frame is doubled by a whole step, and on Users 1-3 (596 recordings,
    true labels, ``python -m bridge.evaluation.prediction_error``) the one-frame error is
    smallest at 0.7 (RMS 10.05 -> 9.29 mm; of the pairs of markers closer than 15 mm the
    prediction prefers the swap 12.8 instead of 17.7 times per 1000), but the bridge's
    labels are not better for it: ``frame_cost`` over two-hand takes with bursts, 1 -> 0.7,
    frames wrong: User 1 capture2 398 -> 396, User 2 capture2 13 -> 21, capture3 47 -> 40,
    capture4 47 -> 40, User 3 capture2 256 -> 290, capture3 51 -> 79 (each user calibrated
    on its capture1), 812 -> 866 wrong on Users 1-3 in all (0.85, on User 2 capture2 and
    User 3: in between); User 4 capture2 159 -> 158, the demo 99.25 % either way with 0.92 ->
    0.75 % of its frames calling the CNN in the frame.
    backend: where the tracker's arithmetic runs (the gated assignment, the distance
    statistics, the swap and unmatched searches, the shape z-scores, the marker table and the
    motion update): "compiled" (``bridge.tracking._shape_kernel``, the same results in C++: a
    two-hand frame 0.96 -> 0.61 ms on the AMD EPYC VM), "python", or "auto" (compiled when
    built).
    """

    gate_mm: float = 35.0
    min_tracked: int = 5
    max_gap_s: float = 0.25
    method: str = "palmp"
    retry_method: str = "multi"
    shape_weight_mm2: float = 16.0
    swap_margin_mm2: float = 600.0
    shape_min_frames: int = 5
    shape_std_range_mm: tuple[float, float] = (2.0, 6.0)
    shape_horizon: int = 60
    suspect_z2: float = 9.0
    ghost_gate_mm: float = 8.0
    ghost_recheck_frames: int = 30
    min_points: int = 4
    repair_markers: int = 0
    reacquire_gate_mm: float = 15.0
    reacquire_ratio: float = 1.5
    drop_worst: int = 2
    max_cnn_calls: int = 2
    max_cnn_calls_behind: int = 1
    defer_confirmation: bool = False
    ghost_model_mm: float = 25.0
    ghost_persist_mm: float = 20.0
    scratch_method: str | None = "pca"
    agreement_hold_s: float = 0.05
    velocity_gain: float = 1.0
    backend: str = "auto"

    def __post_init__(self) -> None:
        for f in fields(self):  # a settings file's "0.7" or true must not reach the comparisons
            value = getattr(self, f.name)
            if isinstance(f.default, float) and (isinstance(value, bool)
                                                 or not isinstance(value, (int, float))):
                raise TrackerConfigError(f"{f.name} must be a number, got {value!r}")
        if self.backend not in BACKENDS:
            raise TrackerConfigError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "compiled" and _shape_kernel is None:
            raise TrackerConfigError("backend 'compiled' asked for, but "
                                     "bridge.tracking._shape_kernel was not built")
        for name in ("gate_mm", "max_gap_s", "ghost_gate_mm", "ghost_persist_mm"):
            if not getattr(self, name) > 0:
                raise TrackerConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not isinstance(self.repair_markers, int) or not 0 <= self.repair_markers <= 4:
            raise TrackerConfigError(
                f"repair_markers must be an integer in [0, 4], got {self.repair_markers!r}")
        if not self.reacquire_ratio >= 1.0:
            raise TrackerConfigError(f"reacquire_ratio must be >= 1, got {self.reacquire_ratio!r}")
        for name in ("shape_weight_mm2", "swap_margin_mm2", "suspect_z2", "reacquire_gate_mm",
                     "ghost_model_mm"):
            if not getattr(self, name) >= 0:
                raise TrackerConfigError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.velocity_gain <= 2.0:  # numbers only, by the loop above
            raise TrackerConfigError(
                f"velocity_gain must be in [0, 2], got {self.velocity_gain!r}")
        if not 0.0 <= self.agreement_hold_s < float("inf"):
            raise TrackerConfigError(
                f"agreement_hold_s must be a finite number >= 0, got {self.agreement_hold_s!r}")
        if 0 < self.ghost_model_mm < self.reacquire_gate_mm:
            raise TrackerConfigError(
                f"ghost_model_mm must be 0 (off) or at least reacquire_gate_mm "
                f"({self.reacquire_gate_mm!r}), got {self.ghost_model_mm!r}")
        if not isinstance(self.drop_worst, int) or not 0 <= self.drop_worst <= 4:
            raise TrackerConfigError(
                f"drop_worst must be an integer in [0, 4], got {self.drop_worst!r}")
        for name in ("min_tracked", "shape_min_frames", "shape_horizon", "ghost_recheck_frames",
                     "min_points", "max_cnn_calls", "max_cnn_calls_behind"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise TrackerConfigError(f"{name} must be an integer >= 1, got {value!r}")
        lo, hi = self.shape_std_range_mm
        if not 0 < lo < hi:
            raise TrackerConfigError(
                f"shape_std_range_mm must be (low, high) with 0 < low < high, got "
                f"{self.shape_std_range_mm!r}"
            )


def shape_backend(config: TrackerConfig) -> str:
    """Where a tracker with this config runs its shape arithmetic: "compiled" or "python"."""
    return "compiled" if config.backend != "python" and _shape_kernel is not None else "python"


class TrackResult(NamedTuple):
    """One frame of one hand.

    labels: (N,) int marker index per input point, -1 unlabeled. markers_mm: (M, 3) mm in
    marker-set order, NaN where not labeled. state: "tracked" (all labels carried),
    "relabeled" (some or all from the CNN), "implausible" (every labeling failed the check;
    labels are the cheapest attempt's), "too_few_markers" (too few points to label), "lost"
    (no points). method: "tracking" or the CNN method
    of the new labels. relabeled: points labeled by the CNN this frame. cnn_calls: labeler
    calls this frame. check: the payload of the check on the returned labels (None if none ran).
    deferred: the check rejected these tracked labels and the relabel that confirms or
    corrects them waits for ``HandTracker.confirm`` (``TrackerConfig.defer_confirmation``,
    ``agreement_hold_s``).
    """

    labels: np.ndarray
    markers_mm: np.ndarray
    state: str
    method: str
    relabeled: int
    cnn_calls: int
    check: Any
    deferred: bool = False


class _ShapeStats:
    """Running mean and variance of the distances between every pair of labels (mm)."""

    def __init__(self, n: int, horizon: int, compiled: bool = False) -> None:
        self.count = np.zeros((n, n))
        self.mean = np.zeros((n, n))
        self.var = np.zeros((n, n))
        self.horizon = horizon
        self.compiled = compiled
        self._off_diagonal = ~np.eye(n, dtype=bool)

    def update(self, markers: np.ndarray) -> None:
        """Add one frame's labeled markers (M, 3) mm, NaN where not seen."""
        if self.compiled:
            _shape_kernel.shape_update(self.count, self.mean, self.var, markers,
                                       float(self.horizon))
            return
        seen = np.isfinite(markers[:, 0])
        both = seen[:, None] & seen[None, :]
        both &= self._off_diagonal
        d = _pairwise(np.where(seen[:, None], markers, 0.0))
        self.count += both
        alpha = both / np.minimum(np.maximum(self.count, 1.0), self.horizon)
        delta = (d - self.mean) * both
        self.mean += alpha * delta
        self.var = (1.0 - alpha) * (self.var + alpha * delta * delta)

    def weights(self, min_frames: int, std_range: tuple[float, float]) -> np.ndarray:
        """Inverse variance (1/mm^2) of pairs stable enough to count, 0 elsewhere."""
        lo, hi = std_range
        var = np.maximum(self.var, lo * lo)
        w = 1.0 / var
        w[(self.count < min_frames) | (self.var > hi * hi)] = 0.0
        return w


def _pairwise(p: np.ndarray) -> np.ndarray:
    """(K, K) distances between the rows of p (K, 3), mm."""
    return cdist(p, p)


def _median_rows(x: np.ndarray) -> np.ndarray:
    """``np.median(x, axis=0)`` of finite rows x (K >= 1, D), without its general-case
    overhead (about 30 us against 3 at K = 15): the same partition and the same mean.
    """
    h = len(x) // 2
    if len(x) % 2:
        return np.partition(x, h, axis=0)[h]
    p = np.partition(x, [h - 1, h], axis=0)
    return (p[h - 1] + p[h]) / 2.0


def _sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B) squared distances between the rows of a and b, mm^2."""
    return cdist(a, b, "sqeuclidean")


class HandTracker:
    """Labels of one hand's points, carried from frame to frame (see the module docstring).

    label_fn: ``labeler.label`` or any callable of that signature. side: "left" or "right",
    passed to the labeler. n_labels: markers in the marker set. check: plausibility check of a
    labeling (None: every labeling is accepted). marker_errors: the per-marker error (M,) mm
    of a check's payload; with it, a rejected tracked labeling is first repaired by trying
    the other assignments of the `repair_markers` worst markers' points (swaps, 3-cycles).
    model_markers: where a check's payload (the solved hand) puts every marker, (M, 3) mm or
    None; with it, reappearing markers are re-acquired without the CNN. anchors: labels of
    rigid markers (the back-of-hand triad) that the relabel after a rejected tracked labeling
    keeps from tracking: PalmP then needs no triad search, nor Multi's 20 views when a triad
    marker is hidden (demo replay with bursts, 2400 frames: the time over a 240 Hz frame's
    budget 39 -> 8 ms with two hands, 66 -> 27 ms with one, 99.12 % / 99.42 % of frames right
    either way). groups: (M,) the finger of each label (``MarkerSet.finger_groups``; None: each
    label its own), for ``agreement_hold_s``.
    """

    def __init__(
        self,
        label_fn: LabelFn,
        side: str,
        n_labels: int,
        config: TrackerConfig | None = None,
        check: CheckFn | None = None,
        marker_errors: Callable[[Any], np.ndarray] | None = None,
        model_markers: Callable[[Any], np.ndarray | None] | None = None,
        anchors: tuple[int, ...] = (),
        groups: tuple[int, ...] | None = None,
    ) -> None:
        if side not in SIDES:
            raise TrackerConfigError(f"side must be one of {SIDES}, got {side!r}")
        if n_labels < 3:
            raise TrackerConfigError(f"n_labels must be >= 3, got {n_labels!r}")
        self.label_fn, self.side, self.n_labels = label_fn, side, n_labels
        self.config = config or TrackerConfig()
        self.check = check
        self.marker_errors = marker_errors
        self.model_markers = model_markers
        self.anchors = np.array(anchors, dtype=np.int64)
        self.groups = (np.arange(n_labels) if groups is None
                       else np.array(groups, dtype=np.int64))
        if self.groups.shape != (n_labels,):
            raise TrackerConfigError(f"groups must give one group per label ({n_labels}), "
                                     f"got shape {self.groups.shape}")
        self._model_mm: np.ndarray | None = None
        self._compiled = shape_backend(self.config) == "compiled"
        self._shape = _ShapeStats(n_labels, self.config.shape_horizon, self._compiled)
        self._pos = np.full((n_labels, 3), np.nan)
        self._last_seen = np.full((n_labels, 3), np.nan)
        self._vel = np.zeros((n_labels, 3))
        self._t_ns: int | None = None
        self._ghosts = np.empty((0, 3))
        self._ghost_age = 0
        # last frame's pending points (not remembered ghosts) the hand model could not explain
        self._unexplained = _NO_POINTS
        self._snapshot: np.ndarray | None = None
        self._frames_since_snapshot = 0
        self._deferred: _Deferred | None = None  # a rejected tracked labeling to confirm
        self._agreed: tuple[int, int] | None = None  # (until tracker time ns, finger group)
        self.behind = False
        """Whether other frames wait behind this one (the service's queue; the pipeline sets it
        per frame): the CNN cap is then ``max_cnn_calls_behind``."""

    # -- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the tracked labels (the learnt shape is kept: it is the same glove)."""
        self._pos[:] = np.nan
        self._vel[:] = 0.0
        self._t_ns = None
        self._ghosts = np.empty((0, 3))
        self._unexplained = _NO_POINTS
        self._model_mm = None
        self._deferred = None
        self._agreed = None

    @property
    def tracked(self) -> np.ndarray:
        """(M,) bool: labels carried from the last frame."""
        return np.isfinite(self._pos[:, 0])

    @property
    def is_tracking(self) -> bool:
        """Whether enough labels are carried to track the next frame."""
        return bool(np.count_nonzero(self.tracked) >= self.config.min_tracked)

    @property
    def last_seen_mm(self) -> np.ndarray:
        """(M, 3) mm: where each label was last seen (NaN: never since start)."""
        return self._last_seen

    def predict(self, t_ns: int) -> np.ndarray:
        """(M, 3) mm: the carried labels moved on at ``velocity_gain`` times their velocity to
        t_ns (NaN others).
        """
        if self._t_ns is None:
            return self._pos.copy()
        dt = (t_ns - self._t_ns) * 1e-9
        if dt <= 0.0:
            return self._pos.copy()
        return self._pos + self._vel * (dt * self.config.velocity_gain)

    # -- one frame --------------------------------------------------------------------------
    def update(self, points_mm: np.ndarray, t_ns: int) -> TrackResult:
        """Label this frame's points (N, 3) mm (finite) of this hand at tracker time t_ns."""
        pts = np.asarray(points_mm, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
        n = len(pts)
        if n == 0:
            self.reset()
            return TrackResult(
                np.empty(0, dtype=np.int64), np.full((self.n_labels, 3), np.nan), "lost",
                "tracking", 0, 0, None,
            )
        if self._deferred is not None:
            self.confirm()  # the last frame's relabel before this frame's tracking
        cfg = self.config
        calls = 0
        labels: np.ndarray | None = None
        gap = self._t_ns is None or abs(t_ns - self._t_ns) * 1e-9 > cfg.max_gap_s
        tracking = not gap and self.is_tracking
        if gap:
            self._agreed = None  # a hold is for the pose the CNN saw, not one after a gap
        if n < cfg.min_points and not tracking:
            self.reset()
            return TrackResult(np.full(n, -1, dtype=np.int64), np.full((self.n_labels, 3), np.nan),
                               "too_few_markers", "tracking", 0, 0, None)
        previous, self._unexplained = self._unexplained, _NO_POINTS
        unexplained = np.zeros(n, dtype=bool)
        shown: np.ndarray | None = None  # the points this frame's CNN calls saw (None: all)
        # the cheapest rejected labeling: cost, labels, method, payload, and the labels it
        # started from (tracking's and the hand model's; None for a relabel from scratch)
        best: tuple[float, np.ndarray, str, Any, np.ndarray | None] | None = None
        carried_try: tuple[np.ndarray, str, str, int, Any] | None = None
        found: np.ndarray | None = None  # the labels tracking and the hand model gave
        doubted = np.zeros(n, dtype=bool)  # points whose carried label the shape test doubted
        if tracking:
            carried, ghost, released = self._carry(pts, t_ns)
            if np.count_nonzero(carried >= 0) >= cfg.min_tracked:
                pending = (carried < 0) & ~ghost
                if np.count_nonzero(pending) and np.array_equal(pending, released >= 0):
                    # only labels the shape test doubted: the check judges them, and the
                    # relabel after a rejection relabels them (no partial relabel first)
                    carried = np.where(pending, released, carried)
                    doubted, pending = pending, np.zeros(n, dtype=bool)
                every_label = np.count_nonzero(carried >= 0) == self.n_labels
                if every_label:
                    pending[:] = False  # every label carried: the rest are ghosts, no CNN
                found = carried
                if ((np.count_nonzero(pending) or (ghost.any() and not every_label))
                        and self._model_mm is not None and cfg.reacquire_gate_mm > 0):
                    # remembered ghosts may take a label the model places at them, after the
                    # pending points; those it does not place stay ghosts (not unexplained)
                    found, rest, unexplained = self._reacquire(pts, carried, pending | ghost,
                                                               previous, second=ghost)
                    pending, unexplained = rest & ~ghost, unexplained & ~ghost
                    self._unexplained = pts[unexplained]
                if np.count_nonzero(pending) and n >= cfg.min_points:
                    labels, method = self._relabel_pending(pts, found, unexplained)
                    calls += 1
                    shown = ~unexplained
                    relabeled = int(((labels >= 0) & (found < 0)).sum())
                    state = "relabeled" if relabeled else "tracked"
                    if not relabeled:
                        method = "tracking"
                else:
                    labels, method, relabeled, state = found, "tracking", 0, "tracked"
                ok, cost, payload = self._check(labels, pts)
                if ok:
                    return self._accept(pts, t_ns, labels, state, method, relabeled, calls, payload,
                                        shown)
                best = (cost, labels, method, payload, found)
                carried_try = (labels, state, method, relabeled, payload)
                fixed = self._repair(labels, pts, payload)
                if fixed is not None:
                    labels, payload = fixed
                    return self._accept(pts, t_ns, labels, state, method, relabeled, calls, payload,
                                        shown)
                if calls == 0 and n >= cfg.min_points and (
                        cfg.defer_confirmation or self._held(labels, payload, t_ns)):
                    self._deferred = _Deferred(pts, t_ns, best, carried_try, found, doubted)
                    return TrackResult(labels, self._markers(labels, pts), state, method,
                                       relabeled, 0, payload, deferred=True)
        return self._relabel(pts, t_ns, calls, best, carried_try, found, doubted, shown)

    def confirm(self) -> TrackResult | None:
        """Run the relabel a deferred frame waits for (None when none waits): the CNN from
        scratch but for the anchors, as ``update`` would have, and keep its outcome as that
        frame's track (the tracked labels when it agrees, its own when they pass the check,
        a reset when nothing does). The returned result is that outcome; its labels were not
        published (the deferred ones were).
        """
        d, self._deferred = self._deferred, None
        if d is None:
            return None
        return self._relabel(d.points, d.t_ns, 0, d.best, d.carried_try, d.found, d.doubted,
                             None)

    def _relabel(self, pts: np.ndarray, t_ns: int, calls: int,
                 best: tuple[float, np.ndarray, str, Any, np.ndarray | None] | None,
                 carried_try: tuple[np.ndarray, str, str, int, Any] | None,
                 found: np.ndarray | None, doubted: np.ndarray,
                 shown: np.ndarray | None) -> TrackResult:
        """The frame's labels from scratch (but for the anchors of a rejected tracked
        labeling, carried_try), after `calls` CNN calls so far; the fallbacks when every
        labeling fails the check (see the module docstring).
        """
        cfg = self.config
        n = len(pts)
        if n >= cfg.min_points:
            answered: set[str] = set()
            # a doubted anchor is not kept: the CNN would have to agree with it
            anchored = (self._anchored(np.where(doubted, -1, carried_try[0]))
                        if carried_try is not None else None)
            cap = (min(cfg.max_cnn_calls_behind, cfg.max_cnn_calls) if self.behind
                   else cfg.max_cnn_calls)
            if carried_try is None and cfg.scratch_method is not None:
                res = self.label_fn(pts, method=cfg.scratch_method, side=self.side, known=None)
                calls += 1
                cap += 1  # not counted against max_cnn_calls
                labels = _as_labels(res.labels, n, self.n_labels)
                ok, cost, payload = self._check(labels, pts)
                if ok:
                    return self._accept(pts, t_ns, labels, "relabeled", res.method,
                                        int((labels >= 0).sum()), calls, payload)
            for method in dict.fromkeys((cfg.method, cfg.retry_method)):
                if method in answered:  # PalmP fell back to Multi's views: no second Multi
                    continue
                if calls >= cap:
                    break
                res = self.label_fn(pts, method=method, side=self.side, known=anchored)
                answered.add(res.method)
                calls += 1
                shown = None
                labels = _as_labels(res.labels, n, self.n_labels)
                if carried_try is not None and np.array_equal(labels, carried_try[0]):
                    # the CNN (from scratch but for the anchors) agrees with tracking: two
                    # independent labelings outvote the check (a hand the calibration fits
                    # badly, or a glitch of the tracker's reconstruction, not a swap)
                    c_labels, c_state, c_method, c_relabeled, c_payload = carried_try
                    self._agreed = self._agreement(c_labels, c_payload, t_ns)
                    return self._accept(pts, t_ns, c_labels, c_state, c_method, c_relabeled,
                                        calls, c_payload)
                ok, cost, payload = self._check(labels, pts)
                if (carried_try is not None and doubted.any()
                        and np.array_equal(labels[~doubted], carried_try[0][~doubted])):
                    # it agrees with every label tracking was sure of and relabels only the
                    # doubted ones: accepted like an agreement (the check notwithstanding),
                    # as a partial relabel of them that this relabel agreed with was before
                    new = (labels >= 0) & (labels != carried_try[0]) & doubted
                    return self._accept(pts, t_ns, labels, "relabeled", res.method,
                                        int(new.sum()), calls, payload)
                if ok:
                    relabeled = int((labels >= 0).sum())
                    return self._accept(pts, t_ns, labels, "relabeled", res.method, relabeled,
                                        calls, payload)
                if best is None or cost < best[0]:
                    best = (cost, labels, res.method, payload, None)
        if best is None:  # too few points for the CNN, too few carried labels to track
            self.reset()
            return TrackResult(np.full(n, -1, dtype=np.int64), np.full((self.n_labels, 3), np.nan),
                               "too_few_markers", "tracking", 0, calls, None)
        if carried_try is not None and found is not None and carried_try[3]:
            # the partial relabel without the worst of its new labels (a ghost it took)
            c_labels, c_state, c_method, c_relabeled, c_payload = carried_try
            kept = self._without_worst(c_labels, pts, c_payload, among=found < 0, times=1)
            if kept is not None:
                labels, payload = kept
                left = c_relabeled - 1
                return self._accept(pts, t_ns, labels, "relabeled" if left else "tracked",
                                    c_method if left else "tracking", left, calls, payload, shown)
        _, labels, method, payload, base = best
        kept = self._without_worst(labels, pts, payload)
        if kept is not None:
            labels, payload = kept
            new = int(((labels >= 0) & (True if base is None else base < 0)).sum())
            return self._accept(pts, t_ns, labels, "relabeled" if new else "tracked",
                                method if new else "tracking", new, calls, payload, shown)
        self.reset()
        return TrackResult(labels, self._markers(labels, pts), "implausible", method,
                           int((labels >= 0).sum()), calls, payload)

    # -- internals ----------------------------------------------------------------------------
    def _errors(self, payload: Any) -> np.ndarray | None:
        """The check's per-marker error (M,) mm of a payload, or None (no marker_errors, no
        payload, or not one error per label).
        """
        if self.marker_errors is None or payload is None:
            return None
        err = np.asarray(self.marker_errors(payload), dtype=float)
        return err if err.shape == (self.n_labels,) else None

    def _worst_label(self, labels: np.ndarray, payload: Any) -> int | None:
        """The label the check fitted worst among those given (None: no marker errors)."""
        err = self._errors(payload)
        used = labels[labels >= 0]
        if err is None or not len(used):
            return None
        return int(used[np.argmax(err[used])])

    def _agreement(self, labels: np.ndarray, payload: Any, t_ns: int) -> tuple[int, int] | None:
        """The hold the CNN's agreement with a rejected tracked labeling starts: (until, ns of
        tracker time; the worst-fitting marker's group), or None (off, no marker errors, or
        that marker an anchor: the relabel kept the anchors, so it could not disagree there).
        """
        worst = self._worst_label(labels, payload)
        if self.config.agreement_hold_s <= 0 or worst is None or worst in self.anchors:
            return None
        return t_ns + int(self.config.agreement_hold_s * 1e9), int(self.groups[worst])

    def _held(self, labels: np.ndarray, payload: Any, t_ns: int) -> bool:
        """Whether a rejected tracked labeling falls in the hold: within it (tracker time) and
        its worst-fitting marker on the held finger. Labels the shape test doubted may be on
        others (one glitched marker makes most labels doubted: the demo's pinky pass).
        """
        if self._agreed is None:
            return False
        until, group = self._agreed
        if not 0 <= until - t_ns <= self.config.agreement_hold_s * 1e9:
            return False
        worst = self._worst_label(labels, payload)
        return worst is not None and self.groups[worst] == group

    def _without_worst(self, labels: np.ndarray, pts: np.ndarray, payload: Any,
                       among: np.ndarray | None = None, times: int | None = None
                       ) -> tuple[np.ndarray, Any] | None:
        """A rejected labeling with its worst-fitting points left unlabeled, one at a time up
        to `times` (default ``drop_worst``; a ghost the CNN took for a marker), if that passes
        the check; else None. among: (N,) bool, the points that may be dropped (default all).
        """
        if self.marker_errors is None:
            return None
        for _ in range(self.config.drop_worst if times is None else times):
            err = self._errors(payload)
            idx = np.flatnonzero((labels >= 0) if among is None else (labels >= 0) & among)
            if (err is None or int((labels >= 0).sum()) <= self.config.min_tracked
                    or not len(idx)):
                return None
            labels = labels.copy()
            labels[idx[np.argmax(err[labels[idx]])]] = -1
            ok, _, payload = self._check(labels, pts)
            if ok:
                return labels, payload
        return None

    def _anchored(self, labels: np.ndarray) -> np.ndarray | None:
        """The labeling with only the anchor labels kept (-1 elsewhere), or None when none is
        there: what the relabel after a rejected tracked labeling keeps from tracking.
        """
        if not len(self.anchors):
            return None
        kept = np.where(np.isin(labels, self.anchors), labels, -1)
        return kept if (kept >= 0).any() else None

    def _repair(self, labels: np.ndarray, pts: np.ndarray, payload: Any
                ) -> tuple[np.ndarray, Any] | None:
        """The first plausible relabeling of the worst markers' points, or None."""
        k = self.config.repair_markers
        err = self._errors(payload) if k >= 2 else None
        idx = np.flatnonzero(labels >= 0)
        if err is None or len(idx) < k:
            return None
        worst = idx[np.argsort(err[labels[idx]])[-k:]]  # point indices
        their = labels[worst]
        for perm in _PERMUTATIONS[k]:
            trial = labels.copy()
            trial[worst] = their[list(perm)]
            ok, _, trial_payload = self._check(trial, pts)
            if ok:
                return trial, trial_payload
        return None

    def _reacquire(self, pts: np.ndarray, carried: np.ndarray, pending: np.ndarray,
                   previous: np.ndarray, second: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What the solved hand model says of the pending points: (labels with the points
        unambiguously near a free label's modelled place re-acquired, the points still
        pending, the points it cannot explain).

        A point cannot be explained when it is farther than ``ghost_model_mm`` from every
        free label's modelled place, unless it persists: it lies within ``ghost_persist_mm``
        of a point unexplained in the previous frame (`previous`, (K, 3) mm). second: (N,)
        bool, pending points that take a label only where no other pending point does (the
        remembered ghosts).
        """
        cfg = self.config
        has = carried >= 0
        model = self._model_mm + _median_rows(pts[has] - self._pos[carried[has]])
        placed = np.isfinite(model[:, 0])
        placed[carried[has]] = False
        free = np.flatnonzero(placed)
        idx = np.flatnonzero(pending)
        out, rest = carried.copy(), pending.copy()
        unexplained = np.zeros(len(pts), dtype=bool)
        if not len(free):
            return out, rest, unexplained
        d2 = _sq_dist(pts[idx], model)  # (pending, M)
        gate2 = cfg.reacquire_gate_mm**2
        sub = d2[:, free]
        cost = np.where(sub <= gate2, sub, _BIG)
        if second is not None and second[idx].any():
            cost[second[idx]] += gate2 + 1.0  # dearer than any first-choice match in the gate
        r, c = linear_sum_assignment(cost)
        near = sub[r, c] <= gate2
        r, c = r[near], c[near]
        others = d2.copy()
        others[r, free[c]] = np.inf
        clear = others[r].min(axis=1) >= cfg.reacquire_ratio**2 * sub[r, c]
        r, c = r[clear], c[clear]
        out[idx[r]] = free[c]
        rest[idx[r]] = False
        if cfg.ghost_model_mm > 0:
            far = idx[(sub.min(axis=1) > cfg.ghost_model_mm**2) & rest[idx]]
            if len(far) and len(previous):
                persists = _sq_dist(pts[far], previous).min(axis=1) <= cfg.ghost_persist_mm**2
                far = far[~persists]
            unexplained[far] = True
            rest[far] = False
        return out, rest, unexplained

    def _relabel_pending(self, pts: np.ndarray, known: np.ndarray, unexplained: np.ndarray
                         ) -> tuple[np.ndarray, str]:
        """The CNN's labels of the points with `known` kept, the unexplained points left out
        (and unlabeled); (labels (N,), method).
        """
        cfg = self.config
        n = len(pts)
        if not unexplained.any():
            res = self.label_fn(pts, method=cfg.method, side=self.side, known=known)
            return _as_labels(res.labels, n, self.n_labels), res.method
        keep = np.flatnonzero(~unexplained)
        res = self.label_fn(pts[keep], method=cfg.method, side=self.side, known=known[keep])
        labels = np.full(n, -1, dtype=np.int64)
        labels[keep] = _as_labels(res.labels, len(keep), self.n_labels)
        return labels, res.method

    def _shape_snapshot(self) -> tuple[np.ndarray, np.ndarray]:
        """Shape weights (every SHAPE_REFRESH frames: spreads drift slowly), current means."""
        if self._snapshot is None or self._frames_since_snapshot >= SHAPE_REFRESH:
            cfg = self.config
            self._snapshot = self._shape.weights(cfg.shape_min_frames, cfg.shape_std_range_mm)
            self._frames_since_snapshot = 0
        return self._snapshot, self._shape.mean

    def _markers(self, labels: np.ndarray, pts: np.ndarray) -> np.ndarray:
        """(M, 3) mm: the labeled points in label order, NaN where a label has none."""
        if self._compiled:
            return _shape_kernel.markers_of(labels, pts, self.n_labels)
        out = _nan_rows(self.n_labels).copy()
        keep = labels >= 0
        out[labels[keep]] = pts[keep]
        return out

    def _check(self, labels: np.ndarray, pts: np.ndarray) -> tuple[bool, float, Any]:
        if self.check is None:
            return True, 0.0, None
        return self.check(self._markers(labels, pts))

    def _carry(self, pts: np.ndarray, t_ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Labels carried by gated assignment, (N,) int -1 unmatched; known ghosts (N,)
        bool; and the labels the shape test released, (N,) int, -1 elsewhere.
        """
        cfg = self.config
        gate2 = cfg.gate_mm * cfg.gate_mm
        rows, cost, r, c = self._gated_match(pts, t_ns, gate2)
        released = _unlabeled(len(pts))
        if len(r) >= 2:
            w_all, mu_all = self._shape_snapshot()
            if self._compiled:  # the same steps as below, in one call
                r, c, released = _shape_kernel.carry_shape(
                    w_all, mu_all, rows, r, c, pts, cost, gate2, cfg.swap_margin_mm2,
                    cfg.shape_weight_mm2, cfg.suspect_z2)
            else:
                r, c = self._shape_stage(w_all, mu_all, rows, r, c, pts, cost, gate2, released)
        carried = _unlabeled(len(pts))
        carried[c] = rows[r]
        ghost = np.zeros(len(pts), dtype=bool)
        if len(self._ghosts) and self._ghost_age < cfg.ghost_recheck_frames:
            free = np.flatnonzero(carried < 0)
            if len(free):
                near = _sq_dist(pts[free], self._ghosts).min(axis=1)
                ghost[free[near <= cfg.ghost_gate_mm**2]] = True
        return carried, ghost, released

    def _shape_stage(self, w_all: np.ndarray, mu_all: np.ndarray, rows: np.ndarray,
                     r: np.ndarray, c: np.ndarray, pts: np.ndarray, cost: np.ndarray,
                     gate2: float, released: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The learnt shape's say on the gated match (label rows r -> points c): the swap and
        unmatched searches, then the z-score test; a label it doubts is released (its point's
        entry of released (N,) set to it, in place). Returns the sure labels' r and c.
        """
        cfg = self.config
        labs = rows[r]
        if len(labs) == self.n_labels:  # every label matched: labs is 0..M-1 in order
            w, mu = w_all, mu_all
        else:
            w, mu = w_all[labs][:, labs], mu_all[labs][:, labs]
        if not np.count_nonzero(w):
            return r, c
        d = _pairwise(pts[c])
        if cfg.shape_weight_mm2 > 0:
            c, d = self._swap_search(w, mu, c, d, cost[r], gate2)
            if len(c) < len(pts):
                c, d = self._unmatched_search(w, mu, c, d, cost[r], gate2, pts)
        if cfg.suspect_z2 > 0:
            sure = _shape_z2(w, mu, d) <= cfg.suspect_z2
            released[c[~sure]] = labs[~sure]
            r, c = r[sure], c[sure]
        return r, c

    def _gated_match(self, pts: np.ndarray, t_ns: int, gate2: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The carried labels' rows (K,), the squared distances (K, N) mm^2 of their predictions
        to the points, and the gated assignment: label rows r matched to points c. Each label
        may also stay unmatched, at the cost of the gate: no chain of shifted labels to give
        every label a point (a marker hidden next to a ghost). The compiled kernel answers
        alone when every label's cheapest choice is strict and unshared (nearly every
        tracking frame; the same answer as scipy's), else scipy solves it.
        """
        if self._compiled:
            dt = 0.0 if self._t_ns is None else (t_ns - self._t_ns) * 1e-9
            m = _shape_kernel.gated_match(self._pos, self._vel, dt * self.config.velocity_gain,
                                          pts, gate2)
            rows, cost = m.rows, m.cost
            if m.unique and gate2 < _BIG:  # a gate beyond _BIG ties the unmatched columns
                return rows, cost, m.r, m.c
        else:
            rows = self.tracked.nonzero()[0]
            cost = _sq_dist(self.predict(t_ns)[rows], pts)
        gated = np.where(cost <= gate2, cost, _BIG)
        r, c = linear_sum_assignment(np.hstack([gated, _missing(len(rows), gate2)]))
        keep = c < len(pts)
        return rows, cost, r[keep], c[keep]

    def _swap_search(
        self, w: np.ndarray, mu: np.ndarray, cols: np.ndarray, d: np.ndarray,
        cost_rows: np.ndarray, gate2: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Improve an assignment (label a -> point cols[a]) by swapping pairs of labels.

        w, mu: (K, K) shape weights (1/mm^2) and mean distances (mm) between the K labels;
        d: (K, K) distances (mm) between their points. cost_rows: (K, N) squared distances of
        each label's prediction to every point. Greedy: apply the best improving swap, up to
        three times. Returns the new cols and d.
        """
        cfg = self.config
        cols = cols.copy()
        k = len(cols)
        for _ in range(3):
            pc = cost_rows[:, cols]  # pc[a, b]: label a to the point of label b
            diag = pc.diagonal()
            d_pred = pc + pc.T - diag[:, None] - diag[None, :]
            in_gate = pc <= gate2
            ok = (d_pred < cfg.swap_margin_mm2) & in_gate & in_gate.T
            ii, jj = (ok & _upper(k)).nonzero()
            if len(ii) == 0:
                break
            err = w * (d - mu) ** 2  # (K, K) current shape errors
            row_err = err.sum(axis=1)
            # label i moved to j's point: sum_k w[i, k] (d[j, k] - mu[i, k])^2, k not i, j
            moved_i = (w[ii] * (d[jj] - mu[ii]) ** 2).sum(axis=1) - w[ii, jj] * mu[ii, jj] ** 2
            moved_j = (w[jj] * (d[ii] - mu[jj]) ** 2).sum(axis=1) - w[jj, ii] * mu[jj, ii] ** 2
            d_shape = moved_i + moved_j - (row_err[ii] - err[ii, jj]) - (row_err[jj] - err[jj, ii])
            total = d_pred[ii, jj] + cfg.shape_weight_mm2 * d_shape
            best = int(total.argmin())
            if not total[best] < 0:
                break
            i, j = int(ii[best]), int(jj[best])
            cols[i], cols[j] = cols[j], cols[i]
            perm = np.arange(k)
            perm[i], perm[j] = j, i
            d = d[perm][:, perm]
        return cols, d

    def _unmatched_search(
        self, w: np.ndarray, mu: np.ndarray, cols: np.ndarray, d: np.ndarray,
        cost_rows: np.ndarray, gate2: float, pts: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Give a label an unmatched point instead of its own where the learnt shape says that
        fits better: a ghost nearer the prediction than the marker. Arguments as for
        ``_swap_search``, pts (N, 3) mm; the same cost (prediction + weighted shape), up to
        two moves. Returns the new cols and d.
        """
        cfg = self.config
        cols = cols.copy()
        for _ in range(2):
            unmatched = np.ones(len(pts), dtype=bool)
            unmatched[cols] = False
            free = np.flatnonzero(unmatched)
            pc = cost_rows[:, free]  # (K, U): label a to unmatched point u
            d_pred = pc - cost_rows[np.arange(len(cols)), cols][:, None]
            aa, uu = np.nonzero((d_pred < cfg.swap_margin_mm2) & (pc <= gate2))
            if not len(aa):
                break
            du = cdist(pts[free], pts[cols])  # (U, K)
            row_err = (w[aa] * (d[aa] - mu[aa]) ** 2).sum(axis=1)
            # label a moved to point u: sum_k w[a, k] (du[u, k] - mu[a, k])^2 (w[a, a] = 0)
            moved = (w[aa] * (du[uu] - mu[aa]) ** 2).sum(axis=1)
            total = d_pred[aa, uu] + cfg.shape_weight_mm2 * (moved - row_err)
            best = int(np.argmin(total))
            if not total[best] < 0:
                break
            a, u = int(aa[best]), int(uu[best])
            cols[a] = free[u]
            d = d.copy()
            d[a] = d[:, a] = du[u]
            d[a, a] = 0.0
        return cols, d

    def _accept(
        self, pts: np.ndarray, t_ns: int, labels: np.ndarray, state: str, method: str,
        relabeled: int, calls: int, payload: Any, shown: np.ndarray | None = None,
    ) -> TrackResult:
        """Keep labels as this frame's track and return its result. shown: (N,) bool, the
        points this frame's CNN calls saw (None: all); those it left unlabeled are ghosts.
        """
        markers = self._markers(labels, pts)
        moved = self._t_ns is not None and t_ns > self._t_ns
        dt = (t_ns - self._t_ns) * 1e-9 if moved else 0.0
        if self._compiled:
            self._vel = _shape_kernel.accept_motion(markers, self._pos, self._vel,
                                                    self._last_seen, dt)
        else:
            seen = np.isfinite(markers[:, 0])
            both = seen & self.tracked
            if moved:
                self._vel = np.where(both[:, None], (markers - self._pos) / dt, 0.0)
            else:  # no time passed: the carried labels keep their velocity
                self._vel = np.where(both[:, None], self._vel, 0.0)
            np.copyto(self._last_seen, markers, where=seen[:, None])
        self._pos = markers
        self._t_ns = t_ns
        self._shape.update(markers)
        self._frames_since_snapshot += 1
        model = self.model_markers(payload) if self.model_markers and payload is not None else None
        self._model_mm = None if model is None else np.asarray(model, dtype=np.float64)
        unlabeled = labels < 0
        if calls:
            seen = unlabeled if shown is None else unlabeled & shown
            self._ghosts, self._ghost_age = pts[seen], 0
        else:
            self._ghost_age += 1
        return TrackResult(labels, markers, state, method, relabeled, calls, payload)


class _Deferred(NamedTuple):
    """What ``HandTracker.confirm`` needs of a frame whose rejected tracked labels went out:
    its points (N, 3) mm, time (ns), the rejected labeling (``update``'s ``best`` and
    ``carried_try``), the labels tracking and the hand model gave, the doubted points.
    """

    points: np.ndarray
    t_ns: int
    best: tuple[float, np.ndarray, str, Any, np.ndarray | None]
    carried_try: tuple[np.ndarray, str, str, int, Any]
    found: np.ndarray | None
    doubted: np.ndarray


_PERMUTATIONS = {k: list(permutations(range(k)))[1:] for k in range(2, 5)}
"""Every non-identity permutation of k items."""


@cache
def _missing(k: int, cost: float) -> np.ndarray:
    """(k, k), read-only: the cost of leaving label i unmatched on the diagonal, _BIG elsewhere."""
    out = np.full((k, k), _BIG)
    np.fill_diagonal(out, cost)
    out.flags.writeable = False
    return out


def _unlabeled(n: int) -> np.ndarray:
    """(n,) int64 -1: no point labeled."""
    out = np.empty(n, dtype=np.int64)
    out.fill(-1)
    return out


@cache
def _nan_rows(k: int) -> np.ndarray:
    """(k, 3) NaN, read-only: the template of a marker table with no label seen."""
    out = np.full((k, 3), np.nan)
    out.flags.writeable = False
    return out


@cache
def _upper(k: int) -> np.ndarray:
    """(k, k) bool, True above the diagonal."""
    return np.triu(np.ones((k, k), dtype=bool), 1)


def _shape_z2(w: np.ndarray, mu: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(K,) mean squared z-score of each label's distances d (mm) to the others (0: none)."""
    z2 = (w * (d - mu) ** 2).sum(axis=1)
    n = (w > 0).sum(axis=1)
    return z2 / np.maximum(n, 1)  # a row without weights has z2 0


def _as_labels(labels: Any, n: int, n_labels: int) -> np.ndarray:
    """A labeler's answer, checked: (n,) ints in [-1, n_labels), else InvalidFrame.

    A label given twice keeps its first point only (the others become -1).
    """
    out = np.array(labels, dtype=np.int64)
    if out.shape != (n,):
        raise InvalidFrame(f"labeler returned labels of shape {out.shape}, expected ({n},)")
    if n and (out.min() < -1 or out.max() >= n_labels):
        raise InvalidFrame(f"labeler returned labels outside [-1, {n_labels}): "
                           f"[{out.min()}, {out.max()}]")
    used = out >= 0
    _, first = np.unique(out[used], return_index=True)
    if len(first) < int(used.sum()):
        idx = np.flatnonzero(used)
        dup = np.ones(len(idx), dtype=bool)
        dup[first] = False
        out[idx[dup]] = -1
    return out
