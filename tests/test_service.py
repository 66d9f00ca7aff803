"""Service helpers that need no Zenoh session (the service itself: tests/integration)."""

from __future__ import annotations

import logging

import zenoh

from bridge.service import BridgeService, _CnnShare
from bridge.settings import BridgeSettings


def test_the_cnn_share_is_reported_only_when_a_window_is_full_and_above_the_limit():
    share = _CnnShare(window=10, limit=0.2)
    assert [share.add(1) for _ in range(9)] == [None] * 9
    assert share.add(0) == (0.9, 0.0)  # 9 of 10 frames called the CNN
    calm = [share.add(1 if k < 2 else 0) for k in range(10)]
    assert calm == [None] * 10  # 2 of 10: at the limit, not above
    assert [share.add(3) for _ in range(10)][-1] == (1.0, 0.0)  # calls, not their number
    ghosts = [share.add(1, unlabeled_points=2 if k < 7 else 0) for k in range(10)]
    assert ghosts[-1] == (1.0, 0.7)  # and the frames with points no hand labeled


def test_a_high_cnn_share_is_put_down_to_ghosts_or_to_the_calibration(caplog):
    def never(*args, **kwargs):
        raise AssertionError("no labeling here")

    service = BridgeService(BridgeSettings(), zenoh.Config(), never, warm_up=False)
    with caplog.at_level(logging.WARNING, logger="bridge.service"):
        service._warn_cnn_share(0.4, 0.9)
        service._warn = type(service._warn)(0.0)  # a fresh rate limit for the second line
        service._warn_cnn_share(0.4, 0.1)
    ghosts, calibration = (r.getMessage() for r in caplog.records)
    assert "ghosts or reflections" in ghosts and "90 %" in ghosts
    assert "calibrate" in calibration and "ghosts" not in calibration
