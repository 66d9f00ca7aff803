"""``bridge.evaluation.prediction_error``: the tracker's one-frame prediction, by gain."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bridge.demo_data import demo_recordings
from bridge.evaluation.prediction_error import main, measure, one_step_errors


def _two_markers(a: list[float], b: list[float]) -> np.ndarray:
    """Frames (F, 2, 3) mm of two markers moving along x."""
    return np.array([[[xa, 0.0, 0.0], [xb, 0.0, 0.0]] for xa, xb in zip(a, b)])


def test_a_steady_motion_is_predicted_exactly_at_gain_one_only():
    frames = _two_markers([0, 10, 20, 30], [100, 100, 100, 100])
    e1, pairs, _ = one_step_errors(frames, 1.0)
    e_half, _, _ = one_step_errors(frames, 0.5)
    np.testing.assert_allclose(e1, 0.0)
    np.testing.assert_allclose(np.sort(e_half), [0.0, 0.0, 5.0, 5.0])  # half of 10 mm short
    assert pairs == 0  # 70 mm apart: no close pair


def test_an_overshoot_next_to_another_marker_prefers_the_swap_at_full_gain():
    # A moves 10 mm, then stops 4 mm short of B: a full step lands at 20, past B at 16
    frames = _two_markers([0, 10, 12], [16, 16, 16])
    assert one_step_errors(frames, 1.0)[1:] == (1, 1)  # 8^2 true > 4^2 + 4^2 swapped
    assert one_step_errors(frames, 0.5)[1:] == (1, 0)  # 3^2 true < 1^2 + 4^2 swapped


def test_a_marker_missing_in_any_of_the_three_frames_is_left_out():
    frames = _two_markers([0, 10, 20, 30], [100, 100, 100, 100])
    frames[1, 1] = np.nan  # B unseen in frame 1: no prediction of frame 2 or 3 for it
    errors, _, _ = one_step_errors(frames, 1.0)
    assert len(errors) == 2 and np.isfinite(errors).all()
    assert len(one_step_errors(frames[:2], 1.0)[0]) == 0


def test_measure_on_the_demo_recordings_damps_better_than_full_velocity():
    stats = measure(demo_recordings(("left", "right")), gains=(0.7, 1.0))
    damped, full = stats
    assert (damped.gain, full.gain) == (0.7, 1.0)
    assert damped.close_pairs == full.close_pairs > 0
    assert 0 < damped.rms_mm < full.rms_mm  # the jitter a full step doubles
    assert damped.p99_mm <= damped.p999_mm
    assert 0 <= damped.swap_rate <= full.swap_rate <= 1


def test_main_prints_the_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "pred.json"
    path = str(demo_recordings(("right",))[0])
    assert main([path, "--gains", "0.5", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| gain | RMS error |" in text and "| 0.5 |" in text
    rows = json.loads(out.read_text())
    assert [r["gain"] for r in rows] == [0.5, 1.0]
    assert all({"rms_mm", "p99_mm", "swap_rate"} <= set(r) for r in rows)


def test_main_refuses_a_folder_without_recordings(tmp_path):
    with pytest.raises(SystemExit):
        main([str(tmp_path)])


def test_main_draws_the_panels(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "figures" / "pred.png"
    assert main([str(demo_recordings(("right",))[0]), "--gains", "0.5", "1", "--out",
                 str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
