"""Service helpers that need no Zenoh session (the service itself: tests/integration)."""

from __future__ import annotations

from bridge.service import _CnnShare


def test_the_cnn_share_is_reported_only_when_a_window_is_full_and_above_the_limit():
    share = _CnnShare(window=10, limit=0.2)
    assert [share.add(1) for _ in range(9)] == [None] * 9
    assert share.add(0) == 0.9  # 9 of 10 frames called the CNN
    calm = [share.add(1 if k < 2 else 0) for k in range(10)]
    assert calm == [None] * 10  # 2 of 10: at the limit, not above
    assert [share.add(3) for _ in range(10)][-1] == 1.0  # calls, not their number, count
