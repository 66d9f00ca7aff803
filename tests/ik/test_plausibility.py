"""The plausibility check: swapped labels are flagged, true labels are not."""

from __future__ import annotations

import numpy as np

from bridge.ik import IKSolver, check_plausibility, is_plausible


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
