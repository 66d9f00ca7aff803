"""Calibration: the default, estimation from labeled frames, files and their failure modes."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from bridge.errors import CalibrationError
from bridge.ik import Calibration
from bridge.ik.synthetic import observe, trajectory
from bridge.markerset import default_markerset


@pytest.fixture(scope="module")
def small_hand():
    """A hand 15 % smaller than the default, 120 calibration frames of it (mm)."""
    truth = Calibration.default().scaled(0.85)
    from bridge.ik import HandModel

    model = HandModel.build(truth, side="right")
    rng = np.random.default_rng(5)
    q = trajectory(model, rng, 120, keyframe_every=10)
    return truth, observe(model, q, rng, noise_mm=0.5, max_missing=1)


def test_default_is_for_han19():
    cal = Calibration.default(default_markerset())
    assert cal.markerset_name == "han19"
    assert 0.08 < cal.hand_length_m < 0.3


def test_estimate_recovers_scale_and_geometry(small_hand):
    truth, frames = small_hand
    cal = Calibration.estimate(frames, side="right")
    assert cal.info["template_scale"] == pytest.approx(0.85, abs=0.03)
    assert cal.info["residual_after_mm"] < 1.5
    for c in ("thumb", "index", "pinky"):
        assert np.linalg.norm(cal.chain_origins_m[c] - truth.chain_origins_m[c]) < 4e-3


def test_left_hand_estimate_equals_mirrored_right(small_hand):
    _, frames = small_hand
    right = Calibration.estimate(frames, side="right", refine=False)
    left = Calibration.estimate(frames * [-1.0, 1.0, 1.0], side="left", refine=False)
    assert left.side == "left"
    np.testing.assert_allclose(left.chain_origins_m["index"], right.chain_origins_m["index"],
                               atol=1e-9)


def test_save_load_round_trip(tmp_path, small_hand):
    cal = Calibration.estimate(small_hand[1], side="right", refine=False)
    path = tmp_path / "user.json"
    cal.save(path)
    back = Calibration.load(path)
    for c in cal.chain_origins_m:
        np.testing.assert_array_equal(back.chain_origins_m[c], cal.chain_origins_m[c])
    assert back.marker_segments == cal.marker_segments and back.side == "right"


def test_load_rejects_another_marker_set(tmp_path):
    path = tmp_path / "cal.json"
    Calibration.default().save(path)
    other = replace(default_markerset(), name="glove21")
    with pytest.raises(CalibrationError, match="marker set 'han19'.*not 'glove21'"):
        Calibration.load(path, other)


def test_load_rejects_broken_files(tmp_path):
    path = tmp_path / "cal.json"
    path.write_text("{not json")
    with pytest.raises(CalibrationError, match="cannot read"):
        Calibration.load(path)
    data = Calibration.default().to_dict()
    data["bones_m"]["index_middle"] = [0.0, float("nan"), 0.0]
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="index_middle"):
        Calibration.load(path)
    data = Calibration.default().to_dict() | {"colour": "red"}
    path.write_text(json.dumps(data))
    with pytest.raises(CalibrationError, match="colour"):
        Calibration.load(path)


def test_estimate_fails_clearly(small_hand):
    frames = small_hand[1].copy()
    with pytest.raises(CalibrationError, match="shape"):
        Calibration.estimate(frames[:, :10])
    frames[:, 16] = np.nan  # BackHand1 never seen
    with pytest.raises(CalibrationError, match="triad is complete in 0 of 120"):
        Calibration.estimate(frames)
    with pytest.raises(CalibrationError, match="side"):
        Calibration.estimate(small_hand[1], side="both")


def test_implausible_hand_is_rejected():
    with pytest.raises(CalibrationError, match="implausible hand length"):
        Calibration.default().scaled(5.0)


def test_direct_estimate_without_a_template_is_a_plausible_hand(small_hand):
    truth, frames = small_hand
    cal = Calibration.estimate(frames, side="right", template=None)
    assert cal.info["residual_after_mm"] < cal.info["residual_before_mm"]
    assert 0.6 < cal.hand_length_m / truth.hand_length_m < 1.4


@pytest.mark.parametrize("seed", [0, 3])
def test_refinement_keeps_what_the_markers_do_not_see_near_the_template(seed):
    # hands whose ring finger the old refinement (pulled towards each previous round) bent
    # out of shape: the middle phalanx drifted 45-78 mm, a third of the frames then failed
    # the DIP-tie check
    from bridge.ik import HandModel, IKSolver, is_plausible
    from bridge.ik.synthetic import synthetic_hand

    rng = np.random.default_rng(seed)
    seq = synthetic_hand(Calibration.default(), rng, 300)
    cal_x = observe(seq.truth, synthetic_hand(Calibration.default(), rng, 120,
                                              side=seq.truth.side).q, rng)
    cal = Calibration.estimate(cal_x, default_markerset(), side=seq.truth.side)
    start = Calibration.estimate(cal_x, default_markerset(), side=seq.truth.side, refine=False)
    drift = max(np.linalg.norm(cal.bones_m[s] - start.bones_m[s]) for s in cal.bones_m)
    assert drift * 1e3 < 15.0
    solver = IKSolver(HandModel.build(cal, side=seq.truth.side))
    flagged = sum(not is_plausible(solver.solve(x)) for x in seq.markers_mm)
    assert flagged <= 0.15 * len(seq.markers_mm)


def test_handbridge_calibrate_writes_a_calibration_of_the_recorded_hand(tmp_path, small_hand,
                                                                      write_trc, capsys):
    from bridge.cli import main

    truth, frames = small_hand
    ms = default_markerset()
    write_trc(tmp_path / "take_right.trc", frames, ms.names)
    out = tmp_path / "me.json"
    assert main(["calibrate", str(tmp_path / "take_right.trc"), "--seconds", "0.5",
                 "--out", str(out)]) == 0
    cal = Calibration.load(out, ms)
    assert cal.info["frames"] == 60  # the first half second at 120 Hz
    assert cal.hand_length_m == pytest.approx(truth.hand_length_m, rel=0.05)
    assert cal.side is None  # serves either hand
    assert "residual after calibration" in capsys.readouterr().out
    assert main(["calibrate", str(tmp_path / "nothing"), "--out", str(out)]) == 2
