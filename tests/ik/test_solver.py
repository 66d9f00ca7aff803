"""The IK solver: accuracy, warm and cold starts, limits, left hands and every bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.errors import IKInputError
from bridge.ik import JOINT_NAMES, Calibration, HandModel, IKSolver
from bridge.ik.geometry import MIRROR, quat_xyzw_to_matrix
from bridge.ik.synthetic import synthetic_hand

FIXTURES = Path(__file__).parents[1] / "fixtures"
USER4_CALIBRATION = Path(__file__).parents[2] / "bridge/data/han2018_user4_ik_calibration.json"


def _angle_errors_deg(result, q_true):
    return np.degrees(np.abs(result.joint_angles_rad - q_true[7:]))


def test_cold_start_from_a_flat_hand_converges(right_sequence):
    solver = IKSolver(right_sequence.truth)
    errs = []
    for x, q in zip(right_sequence.markers_mm[::6], right_sequence.q[::6]):
        res = solver.solve(x, warm=False)
        assert res.ok and res.reason == ""
        assert res.residual_mm < 1.5
        errs.append(_angle_errors_deg(res, q))
    assert np.median(errs) < 2.0


def test_warm_tracking_is_accurate_and_takes_few_iterations(right_sequence):
    solver = IKSolver(right_sequence.truth)
    its, errs = [], []
    for x, q in zip(right_sequence.markers_mm, right_sequence.q):
        res = solver.solve(x)
        its.append(res.iterations)
        errs.append(_angle_errors_deg(res, q))
        np.testing.assert_allclose(res.wrist_position_m, q[:3], atol=2e-3)
    assert np.median(its) <= 3
    assert np.median(errs) < 2.0


def test_outputs_have_the_documented_shapes_and_units(right_sequence):
    res = IKSolver(right_sequence.truth).solve(right_sequence.markers_mm[0])
    assert res.joint_angles_rad.shape == (21,) == (len(JOINT_NAMES),)
    assert res.wrist_position_m.shape == (3,) and res.wrist_orientation_xyzw.shape == (4,)
    assert res.openxr_positions_m.shape == (26, 3)
    assert res.openxr_orientations_xyzw.shape == (26, 4)
    np.testing.assert_allclose(np.linalg.norm(res.openxr_orientations_xyzw, axis=1), 1.0)
    # metres: the WRIST joint is the wrist pose, about a metre from the origin here
    np.testing.assert_allclose(res.openxr_positions_m[1], res.wrist_position_m, atol=1e-9)
    assert 0.5 < np.linalg.norm(res.wrist_position_m) < 3.0


def test_joint_limits_hold_even_for_impossible_markers(right_sequence):
    x = right_sequence.markers_mm[0].copy()
    tip = right_sequence.truth.markerset.index("IndexTip")
    x[tip] += [0.0, 80.0, 0.0]  # far behind the back of the hand
    solver = IKSolver(right_sequence.truth)
    res = solver.solve(x, warm=False)
    lo, hi = right_sequence.truth.lower_rad, right_sequence.truth.upper_rad
    assert ((res.joint_angles_rad >= lo - 1e-12) & (res.joint_angles_rad <= hi + 1e-12)).all()
    assert res.marker_errors_mm[tip] > 20


def test_missing_markers_are_solved_around(right_sequence):
    solver = IKSolver(right_sequence.truth)
    x = right_sequence.markers_mm[10].copy()
    x[[3, 9, 17]] = np.nan  # thumb tip, middle tip, one triad marker
    res = solver.solve(x, warm=False)
    assert res.ok
    assert not res.visible[[3, 9, 17]].any()
    assert res.marker_errors_mm[[3, 9, 17]].tolist() == [0] * 3
    assert np.isfinite(res.joint_angles_rad).all()
    assert res.residual_mm < 1.5


@pytest.mark.parametrize("missing, why", [
    (list(range(19)), "0 palm markers"),
    ([0, 4, 7, 10, 13, 16, 17], "1 palm markers"),
])
def test_too_few_markers_is_a_flagged_pose_not_nan(right_sequence, missing, why):
    solver = IKSolver(right_sequence.truth)
    good = solver.solve(right_sequence.markers_mm[0])
    x = right_sequence.markers_mm[1].copy()
    x[missing] = np.nan
    res = solver.solve(x)
    assert not res.ok and res.reason.startswith("too_few_markers") and why in res.reason
    # the last good pose, finite
    np.testing.assert_array_equal(res.joint_angles_rad, good.joint_angles_rad)
    assert np.isfinite(res.openxr_positions_m).all()


def test_before_any_solve_a_failure_returns_the_rest_pose(default_model):
    res = IKSolver(default_model).solve(np.full((19, 3), np.nan))
    assert not res.ok
    assert (res.joint_angles_rad == 0).all() and np.isfinite(res.openxr_orientations_xyzw).all()


def test_infinite_values_count_as_missing(right_sequence):
    x = right_sequence.markers_mm[0].copy()
    x[5] = [np.inf, 0, 0]
    res = IKSolver(right_sequence.truth).solve(x)
    assert res.ok and not res.visible[5]


def test_wrong_shape_raises(default_model):
    with pytest.raises(IKInputError, match=r"\(19, 3\).*\(18, 3\)"):
        IKSolver(default_model).solve(np.zeros((18, 3)))


def test_collinear_palm_markers_are_too_few(right_sequence):
    x = right_sequence.markers_mm[0].copy()
    ms = right_sequence.truth.markerset
    palm = [i for i, m in enumerate(ms.markers) if m.segment == "palm"]
    a, b = x[palm[0]], x[palm[1]]
    for j, i in enumerate(palm):
        x[i] = a + (b - a) * j
    res = IKSolver(right_sequence.truth).solve(x, warm=False)
    assert not res.ok and "line" in res.reason


def test_garbage_markers_do_not_produce_nan(right_sequence):
    rng = np.random.default_rng(9)
    solver = IKSolver(right_sequence.truth)
    for _ in range(5):
        res = solver.solve(rng.normal(0, 300, size=(19, 3)), warm=False)
        assert np.isfinite(res.joint_angles_rad).all() and np.isfinite(res.residual_mm)
        assert not res.ok or res.residual_mm > 10


def test_commit_false_leaves_the_warm_start_alone(right_sequence):
    solver = IKSolver(right_sequence.truth)
    solver.solve(right_sequence.markers_mm[0])
    q = solver.q
    x = right_sequence.markers_mm[1].copy()
    x[[3, 6]] = x[[6, 3]]
    solver.solve(x, commit=False)
    np.testing.assert_array_equal(solver.q, q)
    solver.reset()
    assert not solver.solve(np.full((19, 3), np.nan)).ok


def test_left_hand_is_the_mirror_of_the_right():
    cal = Calibration.default()
    rng = np.random.default_rng(3)
    seq = synthetic_hand(cal, rng, 5, scale_range=(1.0, 1.0), side="right", max_missing=0)
    right = IKSolver(HandModel.build(cal, "right")).solve(seq.markers_mm[2], warm=False)
    left = IKSolver(HandModel.build(cal, "left")).solve(seq.markers_mm[2] * [-1, 1, 1],
                                                        warm=False)
    np.testing.assert_allclose(left.joint_angles_rad, right.joint_angles_rad, atol=1e-9)
    np.testing.assert_allclose(left.openxr_positions_m, right.openxr_positions_m * [-1, 1, 1],
                               atol=1e-12)
    r_right = quat_xyzw_to_matrix(right.openxr_orientations_xyzw)
    r_left = quat_xyzw_to_matrix(left.openxr_orientations_xyzw)
    np.testing.assert_allclose(r_left, MIRROR @ r_right @ MIRROR, atol=1e-9)
    assert np.allclose(np.linalg.det(r_left), 1.0)  # still right-handed frames


def test_abduction_range_closes_as_the_mcp_flexes(right_sequence):
    """A fist cannot spread: abduction beyond limit * cos(flexion) is resisted."""
    from bridge.ik.solver import IKConfig

    model = right_sequence.truth
    i_a, i_f = JOINT_NAMES.index("middle_mcp_abduction"), JOINT_NAMES.index("middle_mcp_flexion")
    angles = np.zeros(21)
    angles[i_f], angles[i_a] = np.radians(85), np.radians(20)  # outside the closing range
    x = model.marker_positions_mm(model.configuration(np.eye(3), np.zeros(3), angles))
    free = IKSolver(model, IKConfig(abduction_flexion_m_per_rad=0.0)).solve(x, warm=False)
    walled = IKSolver(model).solve(x, warm=False)
    assert abs(walled.joint_angles_rad[i_a]) < abs(free.joint_angles_rad[i_a]) - np.radians(3)


def test_model_markers_put_hidden_markers_where_the_hand_has_them(right_sequence):
    solver = IKSolver(right_sequence.truth)
    solver.solve(right_sequence.markers_mm[9], warm=False)  # seen whole one frame before
    x = right_sequence.markers_mm[10].copy()
    hidden = [3, 9]  # thumb tip, middle tip
    x[hidden] = np.nan
    res = solver.solve(x)
    assert res.model_markers_mm.shape == (19, 3)
    seen = res.visible
    err = np.linalg.norm(res.model_markers_mm[seen] - x[seen], axis=1)
    np.testing.assert_allclose(err, res.marker_errors_mm[seen], atol=1e-6)  # mm, same frame
    # the warm start keeps the hidden fingers' last pose: the model knows where they are
    hidden_err = np.linalg.norm(res.model_markers_mm[hidden] - right_sequence.markers_mm[10][
        hidden], axis=1)
    assert hidden_err.max() < 10.0


def test_model_markers_of_a_left_hand_are_in_the_tracker_frame():
    cal = Calibration.default()
    seq = synthetic_hand(cal, np.random.default_rng(4), 3, scale_range=(1.0, 1.0),
                         side="right", max_missing=0)
    left_markers = seq.markers_mm[1] * [-1, 1, 1]
    left = IKSolver(HandModel.build(cal, "left")).solve(left_markers, warm=False)
    np.testing.assert_allclose(left.model_markers_mm, left_markers, atol=3.0)


def test_a_joint_stopped_by_its_limit_does_not_keep_the_solve_iterating():
    """The convergence test counts the step the limits let through: a joint clipped at its
    limit on every iteration used to look like a step that never shrinks (8 iterations here).
    """
    from bridge.ik.solver import IKConfig
    from bridge.markerset import default_markerset

    case = np.load(FIXTURES / "han2018_user4_ik_limit_case.npz")
    cal = Calibration.load(USER4_CALIBRATION, default_markerset())
    model = HandModel.build(cal, side="right")
    solver = IKSolver(model)
    solver.seed(case["q_start"])
    res = solver.solve(case["markers_mm"], commit=False)
    long = IKSolver(model, IKConfig(max_iterations_warm=60))
    long.seed(case["q_start"])
    ref = long.solve(case["markers_mm"], commit=False)
    assert res.ok and res.iterations <= 4
    assert abs(res.residual_mm - ref.residual_mm) < 0.05


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_many_visibility_patterns_cost_little_memory_and_solve_the_same(right_sequence,
                                                                        backend):
    """Each pattern's index tables are kept (a soak meets hundreds): they share the tie
    blocks, so a pattern costs about 1 KiB (kernel) or 5 KiB (Python), not the 14 KiB of
    separate 27 x 27 and 21 x 21 matrices.
    """
    import tracemalloc

    from bridge.ik.solver import IKConfig

    solver = IKSolver(right_sequence.truth, IKConfig(backend=backend))
    rng = np.random.default_rng(5)
    x = right_sequence.markers_mm[10]
    hide = [rng.choice(16, size=rng.integers(1, 5), replace=False) for _ in range(200)]
    solver.solve(x, warm=False)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for h in hide:
        y = x.copy()
        y[h] = np.nan
        solver.solve(y, warm=True, commit=False)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    patterns = len({tuple(sorted(h)) for h in hide})
    per_pattern = grown / patterns
    assert per_pattern < (2500 if solver.backend == "compiled" else 7000), per_pattern
    # the same pose from a fresh solver (whose tables are new) for a pattern seen before
    y = x.copy()
    y[hide[7]] = np.nan
    again = IKSolver(right_sequence.truth, IKConfig(backend=backend))
    again.solve(x, warm=False)
    np.testing.assert_allclose(again.solve(y, warm=True, commit=False).joint_angles_rad,
                               solver.solve(y, warm=True, commit=False).joint_angles_rad,
                               atol=1e-9)
