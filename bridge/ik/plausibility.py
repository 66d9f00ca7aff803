"""Is a labeling kinematically possible? The IK residual decides, helped by the previous pose.

Three layers, each usable alone:

1. **Residual** (``check_plausibility(result)``, the cold case): the hand model, within its
   joint limits, must reproduce the labeled markers without straining its soft terms: the RMS
   marker residual stays under ``PLAUSIBLE_RMS_MM``, no DIP is pulled more than
   ``PLAUSIBLE_DIP_TIE_DEG`` off its tie to the PIP, and no marker is off by more than
   ``PLAUSIBLE_MAX_SIGMA`` times its usual residual (``MARKER_SIGMA_MM``: a fingertip is fitted
   to about 1.5 mm, a knuckle marker to about 3 mm, so a 6 mm error means more on a tip).
2. **Temporal** (``check_plausibility(result, previous=..., dt_s=...)``): a tracker always has
   the last accepted pose. A marker's residual is partly systematic (glove, calibration: its
   frame-to-frame correlation is 0.2-0.6 on Users 1-3), so it persists; a swapped label raises
   the residual of the swapped markers at once. The test flags a marker whose residual rose
   since ``previous`` by more than ``PLAUSIBLE_MAX_INCREASE`` times its usual rise
   (``RESIDUAL_INCREASE_MM``), and a joint that moved more than its group's limit
   (``JOINT_CHANGE_DEG``) within ``dt_s``.
3. **Alternatives** (``check_labeling(solver, markers_mm, result, ...)``, needs the solver):
   when a fingertip's residual is high (``SWAP_GATE_SIGMA``), the labelings with the two most
   suspect pairs of nearby fingertips exchanged are solved as well (``SWAP_ALTERNATIVES``
   solves at most, ``commit=False``), and the one with the thumb tip exchanged with the most
   suspect index, middle or ring PIP (``THUMB_PIP_JOINTS``); a labeling that one of them
   explains better by more than ``SWAP_MIN_GAIN`` (sum of squared per-marker sigma scores) is
   implausible. This is what catches adjacent fingertips of a curled hand (10-25 mm apart,
   reachable by the model either way, so that no absolute threshold separates them): the true
   labeling still fits better.

Every number comes from han2018 Users 1-3 (training users; User 4 is held out), derived by
``python -m bridge.evaluation.plausibility_fit`` (the temporal and alternative thresholds from
every 3rd recording of each user: 200 recordings, 20,069 pairs of consecutive frames): the
per-marker residuals after per-recording calibration, and thresholds set as quantiles of true
labelings (each constant states its false-flag budget). docs/ik.md gives the detection and
false-flag rates on User 4.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .joints import JOINT_GROUPS
from .solver import IKResult

try:
    from . import _dls_kernel as _kernel
except ImportError:  # not built: the numbers in numpy (the same ones)
    _kernel = None

if TYPE_CHECKING:
    from ..markerset import MarkerSet
    from .solver import IKSolver

PLAUSIBLE_RMS_MM = 6.0
"""Largest RMS marker residual (mm) of a plausible labeling."""
PLAUSIBLE_DIP_TIE_DEG = 30.0
"""Largest pull of a DIP off its soft tie to the PIP (``IKResult.dip_tie_rad``), degrees: the
tie is part of the IK cost, and a swapped fingertip is often fitted by bending a DIP against it."""
PLAUSIBLE_MAX_SIGMA = 5.0
"""Largest error of any one marker, in units of that marker's ``MARKER_SIGMA_MM``."""
MARKER_SIGMA_MM: dict[str, float] = {
    "ThumbCMC": 2.77, "ThumbMCP": 2.47, "ThumbIP": 2.52, "ThumbTip": 1.72,
    "IndexMCP": 2.96, "IndexPIP": 2.48, "IndexTip": 1.90,
    "MiddleMCP": 2.86, "MiddlePIP": 2.29, "MiddleTip": 1.45,
    "RingMCP": 2.84, "RingPIP": 2.24, "RingTip": 1.37,
    "PinkyMCP": 3.39, "PinkyPIP": 2.49, "PinkyTip": 1.50,
    "BackHand1": 3.04, "BackHand2": 2.71, "BackHand3": 2.84,
}
"""RMS residual of each han19 marker after calibration, mm (han2018 Users 1-3, 13,000 frames)."""
DEFAULT_SIGMA_MM = 2.5
"""The usual residual of a marker not in ``MARKER_SIGMA_MM`` (another marker set), mm."""

# -- temporal ----------------------------------------------------------------------------------
REFERENCE_DT_S = 1.0 / 120.0
"""The frame interval the temporal thresholds were measured at (han2018: 120 Hz), seconds. A
shorter interval is treated as this one: the residual's frame-to-frame noise does not shrink
with the interval, so the limits stay those of one 120 Hz frame."""
MAX_TEMPORAL_DT_S = 0.1
"""Beyond this interval (seconds) since the previous pose, the temporal tests are skipped: the
reference is stale (a lost and re-found hand)."""
RESIDUAL_INCREASE_MM: dict[str, float] = {
    "ThumbCMC": 3.19, "ThumbMCP": 2.96, "ThumbIP": 3.11, "ThumbTip": 2.27,
    "IndexMCP": 3.25, "IndexPIP": 3.03, "IndexTip": 3.19,
    "MiddleMCP": 3.14, "MiddlePIP": 2.89, "MiddleTip": 2.69,
    "RingMCP": 3.07, "RingPIP": 2.66, "RingTip": 2.64,
    "PinkyMCP": 3.54, "PinkyPIP": 3.15, "PinkyTip": 3.01,
    "BackHand1": 3.08, "BackHand2": 2.95, "BackHand3": 3.00,
}
"""The usual rise of each han19 marker's residual from one frame to the next, mm: the 99th
percentile of e_k(t) - e_k(t - 1/120 s) over true labelings (han2018 Users 1-3)."""
DEFAULT_INCREASE_MM = 3.0
"""The usual rise of a marker not in ``RESIDUAL_INCREASE_MM``, mm."""
PLAUSIBLE_MAX_INCREASE = 1.88
"""Largest rise of one marker's residual since the previous frame, in units of that marker's
``RESIDUAL_INCREASE_MM``, at ``REFERENCE_DT_S``: the 99.9th percentile over true labelings of
Users 1-3 (the test alone flags 0.1 % of them; each false flag costs the bridge a CNN call)."""
INCREASE_PER_DOUBLING = 0.18
"""How much ``PLAUSIBLE_MAX_INCREASE`` grows per doubling of the interval beyond
``REFERENCE_DT_S`` (fitted on Users 1-3 with the previous pose 2-12 frames back, so that the
flag rate at every such interval stays at or below the one-frame rate)."""
JOINT_CHANGE_DEG: dict[str, float] = {"thumb": 50.0, "mcp": 53.0, "pip": 48.0, "dip": 43.0}
"""Largest change of any joint of a group (``JOINT_GROUPS``) in one 120 Hz frame, degrees: the
99.9th percentile over true labelings of Users 1-3, times 1.5 (a limit taken from two of the
users flagged up to 1.45 % of the third's frames at 1.0, 0.2 % at 1.5). han2018 hands move fast
and the IK jitters by a few degrees, so this catches gross jumps only."""
JOINT_CHANGE_EXPONENT = 0.7
"""The limits grow as (dt / ``REFERENCE_DT_S``) ** this beyond one frame (fitted like
``INCREASE_PER_DOUBLING``)."""

# -- alternatives --------------------------------------------------------------------------------
TIP_JOINTS = ("thumb_tip", "index_tip", "middle_tip", "ring_tip", "pinky_tip")
"""The joints whose markers ``check_labeling`` exchanges with each other (``Marker.joint``),
and whose errors open its alternatives (``SWAP_GATE_SIGMA``)."""
SWAP_GATE_SIGMA = 2.45
"""``check_labeling`` tries alternatives only when some fingertip is off by more than this many
of its ``MARKER_SIGMA_MM`` (the 90th percentile over true labelings of Users 1-3 that pass the
other tests: about one frame in ten costs the extra solves)."""
SWAP_MAX_DISTANCE_MM = 35.0
"""Only markers closer than this (mm) are exchanged (fingertips, and the thumb tip with a
PIP): a swap of markers farther apart leaves a large residual and fails the residual test."""
SWAP_ALTERNATIVES = 2
"""At most this many pairs of suspect fingertips are solved per labeling, besides one thumb-tip-PIP
pair (``THUMB_PIP_JOINTS``)."""
THUMB_PIP_JOINTS = ("index_pip", "middle_pip", "ring_pip")
"""The joints whose markers ``check_labeling`` also exchanges with the thumb tip's, one pair at
most per labeling beside the fingertip pairs: in a closed hand the thumb tip rests on these
fingers' middle phalanges, and the CNN and tracking then exchange the two labels. They were
User 4 capture2's commonest wrong labels in the bridge (ThumbTip-MiddlePIP in 75 and
ThumbTip-IndexPIP in 27 of its 235 wrong frames, 2026-12-21), which no fingertip pair
tests."""
SWAP_MIN_GAIN = 4.5
"""A labeling is implausible when an alternative lowers the sum of squared sigma scores
sum_k (e_k / sigma_k)^2 by more than this: the 99.9th percentile of that drop over true
labelings of Users 1-3 that pass the other tests (the test alone flags 0.1 % of them)."""

_HAN19_ORDER = tuple(MARKER_SIGMA_MM)
_GROUP_NAMES = tuple(JOINT_GROUPS)
_JOINT_GROUP = np.empty(sum(len(v) for v in JOINT_GROUPS.values()), dtype=int)
for _g, _idx in enumerate(JOINT_GROUPS.values()):
    _JOINT_GROUP[list(_idx)] = _g


def marker_sigma_mm(names: tuple[str, ...] | list[str]) -> np.ndarray:
    """The usual residual (mm) of each named marker, ``DEFAULT_SIGMA_MM`` for unknown names."""
    return np.array([MARKER_SIGMA_MM.get(n, DEFAULT_SIGMA_MM) for n in names])


def marker_increase_mm(names: tuple[str, ...] | list[str]) -> np.ndarray:
    """The usual frame-to-frame rise (mm) of each named marker's residual."""
    return np.array([RESIDUAL_INCREASE_MM.get(n, DEFAULT_INCREASE_MM) for n in names])


_HAN19_SIGMA = marker_sigma_mm(_HAN19_ORDER)
_HAN19_INCREASE = marker_increase_mm(_HAN19_ORDER)


class Plausibility(NamedTuple):
    """The verdict and the numbers behind it."""

    ok: bool
    reason: str
    """Empty when plausible; otherwise which test failed, with the numbers."""
    rms_mm: float
    max_mm: float
    """The largest single-marker error, mm."""
    max_sigma: float
    """The largest single-marker error in units of its usual residual."""
    dip_tie_deg: float
    """The largest pull of a DIP off its tie, degrees."""
    residual_increase: float = 0.0
    """The largest rise of one marker's residual since the previous pose, in units of its
    ``RESIDUAL_INCREASE_MM`` (0 when no previous pose was given or the test was skipped)."""
    joint_change: float = 0.0
    """The largest joint change since the previous pose as a fraction of its group's limit at
    that interval (1 = at the limit; 0 without a previous pose)."""
    swap_gain: float = 0.0
    """The drop of sum_k (e_k / sigma_k)^2 that the best alternative labeling achieved
    (``check_labeling``; 0 when none was tried)."""
    alternatives: int = 0
    """How many alternative labelings ``check_labeling`` solved (0 for ``check_plausibility``)."""


def _increase_limit(dt_s: float, max_increase: float) -> float:
    return max_increase + INCREASE_PER_DOUBLING * math.log2(max(dt_s, REFERENCE_DT_S)
                                                            / REFERENCE_DT_S)


def _joint_limits_rad(dt_s: float, scale: float = 1.0) -> np.ndarray:
    """(21,) the largest plausible change of each joint within dt_s, radians."""
    grow = (max(dt_s, REFERENCE_DT_S) / REFERENCE_DT_S) ** JOINT_CHANGE_EXPONENT
    key = tuple(map(JOINT_CHANGE_DEG.get, _GROUP_NAMES))
    if _LIMIT_CACHE[0] != key:
        _LIMIT_CACHE[:] = [key, np.radians(np.array(key, dtype=float))[_JOINT_GROUP]]
    return _LIMIT_CACHE[1] * (grow * scale)


_LIMIT_CACHE: list = [None, None]


def residual_increase_mm(result: IKResult, previous: IKResult) -> np.ndarray:
    """(M,) the rise of each marker's residual from ``previous`` to ``result``, mm; NaN for a
    marker not seen in both.
    """
    both = np.asarray(result.visible, bool) & np.asarray(previous.visible, bool)
    rise = np.asarray(result.marker_errors_mm, float) - np.asarray(previous.marker_errors_mm,
                                                                   float)
    return np.where(both, rise, np.nan)


def check_plausibility(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                       max_sigma: float = PLAUSIBLE_MAX_SIGMA,
                       dip_tie_deg: float = PLAUSIBLE_DIP_TIE_DEG,
                       sigma_mm: np.ndarray | None = None, *,
                       previous: IKResult | np.ndarray | None = None,
                       dt_s: float | None = None,
                       max_increase: float = PLAUSIBLE_MAX_INCREASE,
                       joint_change_scale: float = 1.0) -> Plausibility:
    """Judge an IK result; an unsolved result (ok False) is never plausible.

    sigma_mm: (M,) usual residual per marker; default: the han19 table when M is 19, else
    ``DEFAULT_SIGMA_MM`` for every marker.
    previous: the last accepted result of the same hand (an ``IKResult``: residual-rise and
    joint tests), or its (21,) joint angles in radians (joint test only); None (or a result
    with ok False) skips the temporal tests, which leaves exactly the residual check.
    dt_s: seconds from ``previous`` to ``result``; required with ``previous`` (ValueError when
    missing). Intervals below ``REFERENCE_DT_S`` count as that; beyond ``MAX_TEMPORAL_DT_S``, or
    negative or not finite (a clock glitch), the temporal tests are skipped. max_increase and
    joint_change_scale loosen or tighten the temporal tests.
    """
    compare = (previous is not None and not (isinstance(previous, IKResult) and not previous.ok)
               and dt_s is not None and 0.0 <= dt_s <= MAX_TEMPORAL_DT_S)
    limits = _joint_limits_rad(dt_s, joint_change_scale) if compare else None
    worst, worst_mm, worst_sigma, tie, k_rise, rise_score, rise_mm, j, change = (
        (_scores_compiled if _kernel is not None else _scores)(
            result, sigma_mm, previous if compare else None, limits))

    def verdict(ok: bool, reason: str, rise: float = 0.0, change: float = 0.0) -> Plausibility:
        return Plausibility(ok, reason, float(result.residual_mm), worst_mm, worst_sigma, tie,
                            rise, change)

    if not result.ok:
        return verdict(False, f"not solved: {result.reason}")
    if result.residual_mm > rms_mm:
        return verdict(False, f"rms residual {result.residual_mm:.1f} mm > {rms_mm:.1f} mm")
    if worst_sigma > max_sigma:
        return verdict(False, f"marker {worst} is off by {worst_mm:.1f} mm = "
                              f"{worst_sigma:.1f} sigma > {max_sigma:.1f}")
    if tie > dip_tie_deg:
        return verdict(False, f"a DIP is {tie:.0f} deg off its tie to the PIP > {dip_tie_deg:.0f}")
    if previous is None or (isinstance(previous, IKResult) and not previous.ok):
        return verdict(True, "")
    if dt_s is None:
        raise ValueError("dt_s (seconds since the previous pose) is required with a previous pose")
    if not compare:  # stale, backwards or NaN: nothing to compare
        return verdict(True, "")
    limit = _increase_limit(dt_s, max_increase)
    if rise_score > limit:
        return verdict(False, f"marker {k_rise}'s residual rose by {rise_mm:.1f} mm in "
                              f"{dt_s * 1e3:.1f} ms = {rise_score:.2f} x its usual rise > "
                              f"{limit:.2f}", rise_score, change)
    if change > 1.0:
        from .joints import JOINT_NAMES

        prev_q = previous.joint_angles_rad if isinstance(previous, IKResult) else previous
        dq = abs(float(result.joint_angles_rad[j]) - float(np.asarray(prev_q)[j]))
        return verdict(False, f"joint {JOINT_NAMES[j]} moved {math.degrees(dq):.0f} deg in "
                              f"{dt_s * 1e3:.1f} ms > its limit "
                              f"{math.degrees(dq / change):.0f} deg", rise_score, change)
    return verdict(True, "", rise_score, change)


_Scores = tuple[int, float, float, float, int, float, float, int, float]
"""(worst marker, its error mm, its sigma score, the largest DIP tie in degrees, the marker
whose residual rose most (-1: none compared), that rise in its usual rises and in mm, the joint
that moved most (-1: none compared), that move as a fraction of its limit)."""


def _scores(result: IKResult, sigma_mm: np.ndarray | float | None,
            previous: IKResult | np.ndarray | None, limits: np.ndarray | None) -> _Scores:
    """check_plausibility's numbers (previous None: no temporal ones; limits: the joints'
    at this interval, rad).
    """
    err = np.asarray(result.marker_errors_mm, dtype=np.float64)
    han19 = len(err) == len(_HAN19_SIGMA)
    if sigma_mm is None:
        sigma_mm = _HAN19_SIGMA if han19 else DEFAULT_SIGMA_MM
    scores = err / sigma_mm
    worst = int(scores.argmax()) if len(err) else 0
    worst_mm = float(err[worst]) if len(err) else 0.0
    worst_sigma = float(scores[worst]) if len(err) else 0.0
    tie = math.degrees(float(np.abs(result.dip_tie_rad).max())) if len(result.dip_tie_rad) else 0.0
    rise_score, k_rise, rise_mm, j, change = 0.0, -1, 0.0, -1, 0.0
    if previous is not None:
        if isinstance(previous, IKResult):
            both = result.visible & previous.visible
            if np.count_nonzero(both):
                rise = err - previous.marker_errors_mm
                z = rise / (_HAN19_INCREASE if han19 else DEFAULT_INCREASE_MM)
                z[~both] = -np.inf
                k_rise = int(z.argmax())
                rise_score, rise_mm = float(z[k_rise]), float(rise[k_rise])
            prev_q = previous.joint_angles_rad
        else:
            prev_q = np.asarray(previous, dtype=np.float64)
        frac = np.abs(result.joint_angles_rad - prev_q) / limits
        j = int(frac.argmax())
        change = float(frac[j])
    return worst, worst_mm, worst_sigma, tie, k_rise, rise_score, rise_mm, j, change


_NONE = np.zeros(0)
_NO_MASK = np.zeros(0, dtype=bool)


def _scores_compiled(result: IKResult, sigma_mm: np.ndarray | float | None,
                     previous: IKResult | np.ndarray | None, limits: np.ndarray | None
                     ) -> _Scores:
    """``_scores`` in the IK kernel (``plausibility_scores``): the same numbers, one call."""
    err = result.marker_errors_mm
    han19 = len(err) == len(_HAN19_SIGMA)
    if sigma_mm is None:
        sigma = _HAN19_SIGMA if han19 else np.full(len(err), DEFAULT_SIGMA_MM)
    else:
        sigma = np.broadcast_to(np.asarray(sigma_mm, dtype=np.float64), np.shape(err))
    increase, prev_vis, prev_err, prev_q = _NONE, _NO_MASK, _NONE, _NONE
    if isinstance(previous, IKResult):
        increase = _HAN19_INCREASE if han19 else np.full(len(err), DEFAULT_INCREASE_MM)
        prev_vis, prev_err, prev_q = (previous.visible, previous.marker_errors_mm,
                                      previous.joint_angles_rad)
    elif previous is not None:
        prev_q = previous
    worst, worst_mm, worst_sigma, tie, k_rise, rise_score, rise_mm, j, change = (
        _kernel.plausibility_scores(err, sigma, result.dip_tie_rad, result.visible, increase,
                                    prev_vis, prev_err, result.joint_angles_rad, prev_q,
                                    _NONE if limits is None else limits))
    return (max(worst, 0), worst_mm, worst_sigma, tie, k_rise, rise_score, rise_mm, j, change)


def is_plausible(result: IKResult, rms_mm: float = PLAUSIBLE_RMS_MM,
                 max_sigma: float = PLAUSIBLE_MAX_SIGMA,
                 dip_tie_deg: float = PLAUSIBLE_DIP_TIE_DEG, *,
                 previous: IKResult | np.ndarray | None = None,
                 dt_s: float | None = None) -> bool:
    """True when the labeling behind an IK result is kinematically possible (see
    ``check_plausibility``; without ``previous``, the residual check alone).
    """
    return check_plausibility(result, rms_mm, max_sigma, dip_tie_deg, previous=previous,
                              dt_s=dt_s).ok


_SWAP_INDICES: dict[int, tuple[MarkerSet, np.ndarray, np.ndarray]] = {}
"""id(marker set) -> (the set, its tip indices, its thumb-tip-PIP pairs): hashing a MarkerSet
costs ~10 us a frame."""


def tip_indices(solver: IKSolver) -> np.ndarray:
    """Indices of the fingertip markers (``TIP_JOINTS``) in the solver's marker set."""
    return _swap_indices(solver.hand.markerset)[0]


def thumb_pip_pairs(solver: IKSolver) -> np.ndarray:
    """(K, 2) marker indices: the thumb tip with each ``THUMB_PIP_JOINTS`` marker of the
    solver's marker set (none without a thumb tip marker).
    """
    return _swap_indices(solver.hand.markerset)[1]


def _swap_indices(markerset: MarkerSet) -> tuple[np.ndarray, np.ndarray]:
    """(tip indices, thumb-tip-PIP pairs) of a marker set, cached by identity."""
    known = _SWAP_INDICES.get(id(markerset))
    if known is None or known[0] is not markerset:
        joints = [m.joint for m in markerset.markers]
        tips = np.array([i for i, j in enumerate(joints) if j in TIP_JOINTS], dtype=int)
        thumb = [i for i, j in enumerate(joints) if j == "thumb_tip"]
        pairs = np.array([(t, i) for t in thumb for i, j in enumerate(joints)
                          if j in THUMB_PIP_JOINTS], dtype=int).reshape(-1, 2)
        tips.setflags(write=False)
        pairs.setflags(write=False)
        if len(_SWAP_INDICES) > 64:
            _SWAP_INDICES.clear()
        known = _SWAP_INDICES[id(markerset)] = (markerset, tips, pairs)
    return known[1], known[2]


def sigma_cost(result: IKResult, sigma_mm: np.ndarray | float | None = None) -> float:
    """sum_k (e_k / sigma_k)^2 over the visible markers (the alternatives' yardstick)."""
    err = np.asarray(result.marker_errors_mm, dtype=np.float64)
    if sigma_mm is None:
        sigma_mm = _HAN19_SIGMA if len(err) == len(_HAN19_SIGMA) else DEFAULT_SIGMA_MM
    return float(np.sum((err / sigma_mm) ** 2))


def suspect_swaps(result: IKResult, markers_mm: np.ndarray, tips: np.ndarray,
                  gate_sigma: float = SWAP_GATE_SIGMA,
                  max_distance_mm: float = SWAP_MAX_DISTANCE_MM,
                  n_alternatives: int = SWAP_ALTERNATIVES,
                  thumb_pairs: np.ndarray | None = None) -> list[tuple[int, int]]:
    """The marker pairs (indices) worth exchanging, most suspect first: none unless some
    visible tip (of ``tips``) is off by more than gate_sigma sigma, or when n_alternatives <= 0;
    then the pairs of visible tips closer than max_distance_mm, ranked by the sum of their
    sigma scores, at most n_alternatives, and after them the one of thumb_pairs (K, 2;
    ``thumb_pip_pairs``) ranked first by the same rule, if any qualifies.
    """
    err = np.asarray(result.marker_errors_mm, dtype=np.float64)
    sigma = _HAN19_SIGMA if len(err) == len(_HAN19_SIGMA) else np.full(len(err),
                                                                         DEFAULT_SIGMA_MM)
    z = err / sigma  # 0 for a hidden marker: its error is 0
    if n_alternatives <= 0 or not (z[tips] > gate_sigma).any():
        return []
    vis = np.asarray(result.visible, bool)
    x = np.asarray(markers_mm, dtype=np.float64)
    tip_pairs = [(int(a), int(b)) for i, a in enumerate(tips) for b in tips[i + 1:]]
    out = _ranked(tip_pairs, z, vis, x, max_distance_mm)[:n_alternatives]
    if thumb_pairs is not None and len(thumb_pairs):
        pairs = [(int(a), int(b)) for a, b in thumb_pairs]
        out += _ranked(pairs, z, vis, x, max_distance_mm)[:1]
    return out


def _ranked(pairs: list[tuple[int, int]], z: np.ndarray, vis: np.ndarray, x: np.ndarray,
            max_distance_mm: float) -> list[tuple[int, int]]:
    """The pairs of visible markers closer than max_distance_mm (mm), the highest summed
    score z first; ties keep the order of pairs.
    """
    ranked = [(z[a] + z[b], a, b) for a, b in pairs
              if vis[a] and vis[b] and np.linalg.norm(x[a] - x[b]) < max_distance_mm]
    ranked.sort(key=lambda r: -r[0])
    return [(a, b) for _, a, b in ranked]


def check_labeling(solver: IKSolver, markers_mm: np.ndarray, result: IKResult, *,
                   previous: IKResult | np.ndarray | None = None, dt_s: float | None = None,
                   start_q: np.ndarray | None = None, warm: bool = True,
                   min_gain: float = SWAP_MIN_GAIN, gate_sigma: float = SWAP_GATE_SIGMA,
                   max_distance_mm: float = SWAP_MAX_DISTANCE_MM,
                   n_alternatives: int = SWAP_ALTERNATIVES) -> Plausibility:
    """The full check: ``check_plausibility`` (residual, and temporal when ``previous`` is
    given), then, for a labeling that passes but has a fingertip off by more than gate_sigma,
    the alternatives: the suspect fingertip pairs and one thumb-tip-PIP pair exchanged
    (``suspect_swaps`` with ``thumb_pip_pairs``) and solved with
    ``solver.solve(..., warm=warm, commit=False)``. Implausible when one lowers
    ``sigma_cost`` by more than min_gain.

    markers_mm: (M, 3) the labeled markers behind ``result``, mm. start_q: the warm start the
    candidate was solved from (``solver.q`` before that solve), so that the alternatives start
    from the same pose; None uses the solver's current warm start (in the pipeline, where the
    candidate is committed: the candidate's own pose). The solver's warm start is left as it
    was. Costs nothing beyond ``check_plausibility`` on about nine labelings in ten (one
    warm solve each, about 250 us, for each alternative on the others).
    """
    verdict = check_plausibility(result, previous=previous, dt_s=dt_s)
    if not verdict.ok:
        return verdict
    pairs = suspect_swaps(result, markers_mm, tip_indices(solver), gate_sigma,
                          max_distance_mm, n_alternatives, thumb_pip_pairs(solver))
    if not pairs:
        return verdict
    x = np.asarray(markers_mm, dtype=np.float64)
    cost = sigma_cost(result)
    saved = solver.q if start_q is not None else None
    best, best_pair, best_cost = -np.inf, pairs[0], cost
    try:
        if start_q is not None:
            solver.seed(start_q)
        for a, b in pairs:
            y = x.copy()
            y[[a, b]] = y[[b, a]]
            alt = solver.solve(y, warm=warm, commit=False)
            if not alt.ok:
                continue
            alt_cost = sigma_cost(alt)
            if cost - alt_cost > best:
                best, best_pair, best_cost = cost - alt_cost, (a, b), alt_cost
    finally:
        if saved is not None:
            solver.seed(saved)
    gain = float(max(best, 0.0))
    verdict = verdict._replace(swap_gain=gain, alternatives=len(pairs))
    if gain > min_gain:
        names = solver.hand.markerset.names
        a, b = best_pair
        return verdict._replace(ok=False, reason=(
            f"{names[a]} and {names[b]} exchanged fit better: sum of squared sigma scores "
            f"{cost:.1f} -> {best_cost:.1f} (drop {gain:.1f} > {min_gain:.1f})"))
    return verdict
