"""Recording: resampling to another frame rate."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.errors import RecordingError
from bridge.recordings import Recording

NAMES = ["A", "B"]


def _moving(frames: int = 5) -> Recording:
    """Two markers moving at constant velocity, 120 Hz, mm: A by (1, 0, 0) a frame, B by
    (0, 2, 0).
    """
    k = np.arange(frames, dtype=float)[:, None]
    a = np.hstack([k, np.zeros_like(k), np.zeros_like(k)])
    b = np.hstack([np.full_like(k, 50.0), 2.0 * k, np.zeros_like(k)])
    return Recording(np.stack([a, b], axis=1), NAMES, 120.0, side="right")


def test_upsampling_interpolates_at_the_new_frame_times() -> None:
    r = _moving(5).resampled(240.0)
    assert r.rate_hz == 240.0 and len(r) == 9 and r.names == NAMES and r.side == "right"
    np.testing.assert_allclose(r.frames[:, 0, 0], np.arange(9) / 2.0)  # A: 0.5 mm a frame
    np.testing.assert_allclose(r.frames[:, 1, 1], np.arange(9) * 1.0)  # B: 1 mm a frame
    np.testing.assert_array_equal(r.frames[::2], _moving(5).frames)  # the recorded frames stay


def test_downsampling_keeps_every_other_frame() -> None:
    r = _moving(5).resampled(60.0)
    assert r.rate_hz == 60.0 and len(r) == 3
    np.testing.assert_array_equal(r.frames, _moving(5).frames[::2])


def test_a_marker_missing_next_door_is_missing_in_between() -> None:
    rec = _moving(3)
    rec.frames[1, 0] = np.nan  # A missing in recorded frame 1
    r = rec.resampled(240.0)  # new frames 0 .. 4 at recorded 0, 0.5, 1, 1.5, 2
    assert np.isnan(r.frames[[1, 2, 3], 0]).all()
    assert np.isfinite(r.frames[[0, 4], 0]).all() and np.isfinite(r.frames[:, 1]).all()


def test_the_same_rate_is_a_copy() -> None:
    rec = _moving(4)
    r = rec.resampled(120.0)
    np.testing.assert_array_equal(r.frames, rec.frames)
    r.frames[0] = 0.0
    assert rec.frames[0, 1, 0] == 50.0


def test_a_rate_that_is_no_multiple_interpolates_between_the_right_frames() -> None:
    r = _moving(6).resampled(240.0 * 100.0 / 120.0)  # 120 Hz to 200 Hz: 0.6 recorded frames
    assert len(r) == 9  # 5 recorded gaps / 0.6
    np.testing.assert_allclose(r.frames[:, 0, 0], np.arange(9) * 0.6)


def test_a_long_recording_keeps_interpolating() -> None:
    rec = _moving(120_001)  # 1000 s at 120 Hz: frame indices far beyond any relative tolerance
    r = rec.resampled(240.0)
    np.testing.assert_allclose(r.frames[-4:, 0, 0], [119_998.5, 119_999.0, 119_999.5,
                                                     120_000.0])


@pytest.mark.parametrize("frames", [0, 1])
def test_too_short_to_interpolate_is_the_same_frames_at_the_new_rate(frames: int) -> None:
    rec = Recording(np.zeros((frames, 2, 3)), NAMES, 120.0, side="right")
    r = rec.resampled(240.0)
    assert r.rate_hz == 240.0 and len(r) == frames


@pytest.mark.parametrize("bad", [0.0, -5.0, float("nan"), float("inf")])
def test_a_bad_rate_is_refused(bad: float) -> None:
    with pytest.raises(RecordingError, match="resample rate must be positive"):
        _moving().resampled(bad)
