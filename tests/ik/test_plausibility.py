"""The plausibility check: swapped labels are flagged, true labels are not; the residual check
alone without a previous pose, the temporal tests with one, the alternative labelings.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bridge.ik import (
    Calibration,
    HandModel,
    IKSolver,
    check_labeling,
    check_plausibility,
    is_plausible,
    plausibility,
)
from bridge.ik.plausibility import (
    MAX_TEMPORAL_DT_S,
    PLAUSIBLE_MAX_INCREASE,
    REFERENCE_DT_S,
    SWAP_MIN_GAIN,
    suspect_swaps,
    thumb_pip_pairs,
    tip_indices,
)
from bridge.ik.synthetic import random_angles


def test_true_labels_pass_and_swapped_thumb_and_little_tips_fail(right_sequence):
    solver = IKSolver(right_sequence.truth)
    ms = right_sequence.truth.markerset
    a, b = ms.index("ThumbTip"), ms.index("PinkyTip")
    flagged = []
    for x in right_sequence.markers_mm[:20]:
        res = solver.solve(x)
        assert is_plausible(res)
        y = x.copy()
        y[[a, b]] = y[[b, a]]
        flagged.append(not is_plausible(solver.solve(y, commit=False)))
    assert all(flagged)


def test_unsolved_results_are_never_plausible(default_model):
    res = IKSolver(default_model).solve(np.full((19, 3), np.nan))
    verdict = check_plausibility(res)
    assert not verdict.ok and "too_few_markers" in verdict.reason


def test_the_reason_names_the_failed_test(right_sequence):
    res = IKSolver(right_sequence.truth).solve(right_sequence.markers_mm[0])
    assert check_plausibility(res, rms_mm=1e-3).reason.startswith("rms residual")
    assert check_plausibility(res, max_sigma=1e-3).reason.startswith("marker ")


def test_sigma_table_follows_the_han19_order():
    from bridge.ik import MARKER_SIGMA_MM
    from bridge.markerset import default_markerset

    assert tuple(MARKER_SIGMA_MM) == default_markerset().names


def test_a_dip_bent_hard_against_its_tie_is_implausible(right_sequence):
    res = IKSolver(right_sequence.truth).solve(right_sequence.markers_mm[0])
    bent = res._replace(dip_tie_rad=np.radians([0.0, 45.0, 0.0, 0.0]))
    verdict = check_plausibility(bent)
    assert not verdict.ok and "DIP" in verdict.reason and verdict.dip_tie_deg == 45.0


# -- temporal tests and alternative labelings -------------------------------------------------
DT = REFERENCE_DT_S


def _two_frames(seed: int, noise_mm: float = 1.5):
    """A random pose and the next frame (joints moved about 1 degree), glove-like noise; the
    previous frame solved and committed. Returns solver, previous result, its q, next markers.
    """
    model = HandModel.build(Calibration.default(), side="right")
    rng = np.random.default_rng(seed)
    a = random_angles(rng, 1)[0]
    q0 = model.configuration(np.eye(3), np.array([0.0, 0.0, 1.0]), a)
    q1 = model.configuration(np.eye(3), np.array([0.0, 0.0, 1.0]),
                             a + np.radians(rng.normal(0.0, 1.0, 21)))
    x0 = model.marker_positions_mm(q0) + rng.normal(0.0, noise_mm, (19, 3))
    x1 = model.marker_positions_mm(q1) + rng.normal(0.0, noise_mm, (19, 3))
    solver = IKSolver(model)
    solver.solve(x0, warm=False)
    prev = solver.solve(x0)
    return solver, prev, solver.q, x1


def _swapped(x, ms, a: str, b: str):
    y = x.copy()
    i, j = ms.index(a), ms.index(b)
    y[[i, j]] = y[[j, i]]
    return y


def test_without_a_previous_pose_the_check_is_the_residual_check(right_sequence):
    solver = IKSolver(right_sequence.truth)
    for x in right_sequence.markers_mm[:10]:
        res = solver.solve(x)
        plain = check_plausibility(res)
        assert check_plausibility(res, previous=None) == plain
        assert plain.residual_increase == plain.joint_change == plain.swap_gain == 0.0
        assert is_plausible(res, previous=None) == plain.ok
        bad = res._replace(ok=False, reason="diverged: test")
        assert check_plausibility(bad, previous=res, dt_s=DT).reason == "not solved: diverged: test"


def test_a_previous_pose_needs_the_interval(right_sequence):
    solver = IKSolver(right_sequence.truth)
    prev = solver.solve(right_sequence.markers_mm[0])
    res = solver.solve(right_sequence.markers_mm[1])
    with pytest.raises(ValueError, match="dt_s"):
        check_plausibility(res, previous=prev)
    # a clock glitch (backwards, NaN) leaves the residual check, never an exception
    for dt in (-DT, float("nan"), float("inf")):
        assert check_plausibility(res, previous=prev, dt_s=dt) == check_plausibility(res)


def test_true_labelings_of_a_moving_hand_pass_every_layer(right_sequence):
    solver = IKSolver(right_sequence.truth)
    prev = None
    for x in right_sequence.markers_mm:
        start = solver.q if prev is not None else None
        res = solver.solve(x)
        verdict = check_labeling(solver, x, res, previous=prev, dt_s=DT, start_q=start)
        assert verdict.ok, verdict.reason
        prev = res


def test_a_swap_the_residual_misses_is_caught_by_the_residual_rise():
    # ring and pinky tips of a curled hand 9 mm apart: the model reaches them either way
    solver, prev, _, x = _two_frames(205)
    ms = solver.hand.markerset
    res = solver.solve(x)
    assert check_plausibility(res, previous=prev, dt_s=DT).ok
    sw = solver.solve(_swapped(x, ms, "RingTip", "PinkyTip"), commit=False)
    assert is_plausible(sw)  # the residual check alone passes it
    verdict = check_plausibility(sw, previous=prev, dt_s=DT)
    assert not verdict.ok and "residual rose" in verdict.reason
    assert verdict.residual_increase > PLAUSIBLE_MAX_INCREASE
    # the same rise over a longer interval, or from a stale reference, is not flagged
    assert check_plausibility(sw, previous=prev, dt_s=MAX_TEMPORAL_DT_S * 2).ok


def _a_swap_past_the_residual_tests(seed: int, a: str, b: str):
    """``_two_frames(seed)`` with markers a and b exchanged in the next frame: the true
    labeling passes ``check_labeling``, the exchange passes the residual and temporal tests.
    Returns solver, previous result, its q, the exchanged markers and their solve.
    """
    solver, prev, q_before, x = _two_frames(seed)
    res = solver.solve(x)
    assert check_labeling(solver, x, res, previous=prev, dt_s=DT, start_q=q_before).ok
    y = _swapped(x, solver.hand.markerset, a, b)
    sw = solver.solve(y, commit=False)
    assert is_plausible(sw) and check_plausibility(sw, previous=prev, dt_s=DT).ok
    return solver, prev, q_before, y, sw


def test_a_swap_only_the_alternative_labeling_reveals():
    # ring and pinky tips 24 mm apart: residual and residual rise pass, the true labeling
    # (the swap undone) fits far better
    solver, prev, q_before, y, sw = _a_swap_past_the_residual_tests(58, "RingTip", "PinkyTip")
    q_after_commit = solver.q
    verdict = check_labeling(solver, y, sw, previous=prev, dt_s=DT, start_q=q_before)
    assert not verdict.ok and "RingTip and PinkyTip exchanged" in verdict.reason
    assert verdict.swap_gain > SWAP_MIN_GAIN and verdict.alternatives >= 1
    assert np.array_equal(solver.q, q_after_commit)  # the warm start is left as it was
    # the cold case (no previous pose) tries the alternatives too
    assert not check_labeling(solver, y, sw).ok


def test_the_thumb_tip_is_exchanged_with_the_index_middle_and_ring_pips():
    solver, *_ = _two_frames(0)
    names = solver.hand.markerset.names
    assert [(names[a], names[b]) for a, b in thumb_pip_pairs(solver)] == [
        ("ThumbTip", "IndexPIP"), ("ThumbTip", "MiddlePIP"), ("ThumbTip", "RingPIP")]


def test_suspect_swaps_ranks_the_tip_pairs_then_adds_the_most_suspect_thumb_pair():
    solver, *_ = _two_frames(0)
    ms = solver.hand.markerset
    i = {n: ms.index(n) for n in ("ThumbTip", "IndexPIP", "MiddlePIP", "RingPIP", "IndexTip",
                                  "MiddleTip", "RingTip")}
    err = np.zeros(19)
    err[[i["ThumbTip"], i["MiddlePIP"], i["IndexPIP"], i["IndexTip"], i["MiddleTip"],
         i["RingPIP"]]] = (10.0, 8.0, 2.0, 6.0, 1.0, 20.0)  # mm: the thumb tip off, MiddlePIP
    # more than IndexPIP, RingPIP most but too far away to be exchanged
    x = np.zeros((19, 3))
    x[:, 0] = np.arange(19) * 100.0  # every marker far from every other ...
    for name, at in (("ThumbTip", 0.0), ("IndexPIP", 5.0), ("MiddlePIP", 10.0),
                     ("IndexTip", 15.0), ("MiddleTip", 20.0), ("RingPIP", 2000.0)):
        x[i[name]] = (at, 0.0, 0.0)  # ... but these, all near the thumb tip but RingPIP
    res = SimpleNamespace(marker_errors_mm=err, visible=np.ones(19, bool))
    tips, thumb = tip_indices(solver), thumb_pip_pairs(solver)
    # the tip pairs by summed sigma score, at most two; then MiddlePIP, which outranks IndexPIP
    pairs = suspect_swaps(res, x, tips, thumb_pairs=thumb)
    assert pairs == [(i["ThumbTip"], i["IndexTip"]), (i["ThumbTip"], i["MiddleTip"]),
                     (i["ThumbTip"], i["MiddlePIP"])]
    assert suspect_swaps(res, x, tips) == pairs[:2]
    assert suspect_swaps(res, x, tips, thumb_pairs=np.zeros((0, 2), int)) == pairs[:2]
    assert suspect_swaps(res, x, tips, n_alternatives=0, thumb_pairs=thumb) == []
    err[i["ThumbTip"]] = err[i["IndexTip"]] = 0.0  # no fingertip off: no alternative at all
    assert suspect_swaps(res, x, tips, thumb_pairs=thumb) == []


def test_a_thumb_tip_taken_for_a_pip_only_the_thumb_alternative_reveals():
    # a closed hand, the thumb tip 9 mm from the index PIP: residual and residual rise pass
    # the exchange, no fingertip pair explains it, the thumb-tip-PIP alternative does
    solver, prev, q_before, y, sw = _a_swap_past_the_residual_tests(331, "ThumbTip", "IndexPIP")
    ms = solver.hand.markerset
    tips = tip_indices(solver)
    pairs = suspect_swaps(sw, y, tips, thumb_pairs=thumb_pip_pairs(solver))
    assert pairs[-1] == (ms.index("ThumbTip"), ms.index("IndexPIP"))
    assert len(pairs) == len(suspect_swaps(sw, y, tips)) + 1  # one beside the tip pairs
    verdict = check_labeling(solver, y, sw, previous=prev, dt_s=DT, start_q=q_before)
    assert not verdict.ok and "ThumbTip and IndexPIP exchanged" in verdict.reason


def test_a_joint_jump_beyond_its_limit_is_implausible(right_sequence):
    from bridge.ik import JOINT_NAMES

    solver = IKSolver(right_sequence.truth)
    res = solver.solve(right_sequence.markers_mm[0])
    jumped = res.joint_angles_rad.copy()
    jumped[JOINT_NAMES.index("index_mcp_flexion")] -= np.radians(70.0)
    verdict = check_plausibility(res, previous=jumped, dt_s=DT)
    assert not verdict.ok and "index_mcp_flexion" in verdict.reason
    assert verdict.joint_change > 1.0
    assert not is_plausible(res, previous=jumped, dt_s=DT)
    assert check_plausibility(res, previous=jumped, dt_s=10 * DT).ok  # 70 deg in 83 ms is fine
    assert check_plausibility(res, previous=res.joint_angles_rad, dt_s=DT).ok


@pytest.mark.skipif(plausibility._kernel is None, reason="bridge.ik._dls_kernel not built")
def test_the_kernels_numbers_are_numpys(right_sequence):
    solver = IKSolver(right_sequence.truth)
    rng = np.random.default_rng(4)
    results = []
    for x in right_sequence.markers_mm[:12]:
        y = x.copy()
        y[rng.choice(19, int(rng.integers(0, 4)), replace=False)] = np.nan  # hidden markers
        if rng.random() < 0.5:  # now and then a swap: large errors, rises, joint moves
            a, b = rng.choice(19, 2, replace=False)
            y[[a, b]] = y[[b, a]]
        results.append(solver.solve(y))
    limits = plausibility._joint_limits_rad(REFERENCE_DT_S)
    compared = 0
    for prev, res in zip(results, results[1:], strict=False):
        for previous, sigma in ((prev, None), (prev.joint_angles_rad, None), (None, None),
                                (prev, 3.0), (None, np.linspace(1.0, 4.0, 19))):
            args = (res, sigma, previous, None if previous is None else limits)
            want, got = plausibility._scores(*args), plausibility._scores_compiled(*args)
            assert got == want
            compared += previous is not None and want[4] >= 0
    assert compared >= 10  # the rise test compared markers seen in both solves


@pytest.mark.skipif(plausibility._kernel is None, reason="bridge.ik._dls_kernel not built")
def test_the_verdicts_alike_with_and_without_the_kernel(right_sequence, monkeypatch):
    solver = IKSolver(right_sequence.truth)
    ms = right_sequence.truth.markerset
    a, b = ms.index("RingTip"), ms.index("PinkyTip")

    def verdicts() -> list[tuple]:
        out, prev = [], None
        for k, x in enumerate(right_sequence.markers_mm[:30]):
            y = x.copy()
            if k % 4 == 3:
                y[[a, b]] = y[[b, a]]
            res = solver.solve(y, commit=False)
            v = check_plausibility(res, previous=prev, dt_s=REFERENCE_DT_S)
            out.append(tuple(v))
            prev = res if v.ok else prev
        return out

    compiled = verdicts()
    monkeypatch.setattr(plausibility, "_kernel", None)
    assert verdicts() == compiled
    assert sum(not v[0] for v in compiled) >= 5  # the swaps fail
