"""``handbridge eval-ik`` end to end on a few synthetic frames and a short recording."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bridge.cli import main
from bridge.ik import Calibration, HandModel
from bridge.ik.synthetic import observe, trajectory

KEYS = ("median_joint_error_deg", "p95_joint_error_deg", "rms_residual_mm", "us_per_frame_warm",
        "us_per_frame_cold", "swap_detection_rate")


def test_synthetic_json_has_the_keys(tmp_path):
    out = tmp_path / "ik.json"
    assert main(["eval-ik", "--synthetic", "40", "--seed", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for key in KEYS:
        assert data[key] is not None, key
    assert data["median_joint_error_deg"] < 5
    assert data["synthetic"]["frames"] == 40
    assert data["synthetic"]["swap_detection_rate_residual_only"] is not None


def test_data_mode_on_a_trc(tmp_path, write_trc):
    model = HandModel.build(Calibration.default().scaled(1.1), "right")
    rng = np.random.default_rng(0)
    x = observe(model, trajectory(model, rng, 300), rng, noise_mm=1.0, max_missing=0)
    path = tmp_path / "take_right.trc"
    names = model.markerset.names
    write_trc(path, x, names)
    out = tmp_path / "ik.json"
    assert main(["eval-ik", "--data", str(path), "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["data"]["frames"] == 180  # 300 - the first second
    assert data["rms_residual_mm"] < 2.5
    assert data["median_joint_error_deg"] is None  # no ground truth on recordings
    for key in ("swap_detection_rate", "swap_detection_rate_temporal",
                "swap_detection_rate_residual_only", "false_flag_rate",
                "false_flag_rate_temporal", "false_flag_rate_residual_only",
                "cold_swap_detection_rate", "alternative_solves_per_frame"):
        assert 0.0 <= data["data"][key] <= 1.0 or key == "alternative_solves_per_frame", key
    # the layers only add flags: the full check flags at least what the residual check does
    assert data["data"]["swap_detection_rate"] >= data["data"]["swap_detection_rate_residual_only"]
    assert data["data"]["false_flag_rate"] <= data["data"]["false_flag_rate_residual_only"] + 0.02


def test_missing_data_path_is_a_clear_error(capsys, tmp_path):
    assert main(["eval-ik", "--data", str(tmp_path / "nope.trc")]) == 1
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("n", ["-3"])
def test_negative_frame_count(capsys, n):
    assert main(["eval-ik", "--synthetic", n]) == 2
