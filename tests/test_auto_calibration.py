"""The background calibration of a hand served without a calibration file."""

from __future__ import annotations

import time

import numpy as np
import pytest

from bridge.auto_calibration import AutoCalibration
from bridge.ik import Calibration, HandModel
from bridge.ik.synthetic import observe, trajectory


def _wait(auto: AutoCalibration, timeout_s: float = 120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if (cal := auto.ready()) is not None or auto.done:
            return cal
        time.sleep(0.05)
    raise AssertionError("no answer from the calibration process")


def test_the_hand_is_calibrated_from_its_first_accepted_frames():
    truth = Calibration.default().scaled(0.85)
    model = HandModel.build(truth, side="right")
    rng = np.random.default_rng(2)
    frames = observe(model, trajectory(model, rng, 60, keyframe_every=10), rng, noise_mm=0.5)
    auto = AutoCalibration("right", frames=40)
    for f in frames[:39]:
        auto.add(f)
    assert auto.ready() is None and not auto.done  # still collecting
    auto.add(frames[39])
    cal = _wait(auto)
    assert cal is not None and auto.done
    assert cal.hand_length_m == pytest.approx(truth.hand_length_m, rel=0.05)
    auto.add(frames[40])  # nothing more is collected
    assert auto.ready() is None


def test_a_failed_estimate_keeps_the_default(caplog):
    auto = AutoCalibration("left", frames=20)
    for _ in range(20):
        auto.add(np.full((19, 3), np.nan))  # no triad ever seen
    assert _wait(auto) is None and auto.done
    assert "the default stays" in caplog.text


def test_discarded_frames_do_not_count():
    auto = AutoCalibration("right", frames=3)
    auto.add(np.zeros((19, 3)))
    auto.add(np.zeros((19, 3)))
    auto.discard()  # e.g. the bridge's warm-up frame, another hand
    auto.add(np.zeros((19, 3)))
    auto.add(np.zeros((19, 3)))
    assert auto._future is None  # two of three frames: still collecting
