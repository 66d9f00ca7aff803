"""PoseMonitor: what it counts from the pose frames it is given (no Zenoh: a stand-in session)."""

from __future__ import annotations

import time

from bridge.evaluation.monitor import PoseMonitor
from bridge.wire.convert import HandPoseOut, PoseFrame, encode_pose_frame


class _Session:
    def declare_subscriber(self, _key, _handler):
        return self


class _Sample:
    def __init__(self, payload: bytes) -> None:
        self.payload = self
        self._bytes = payload

    def to_bytes(self) -> bytes:
        return self._bytes


def _pose(n: int, state_of_left: str = "lost") -> _Sample:
    now = time.time_ns()
    hand = HandPoseOut.lost("left", 19)
    if state_of_left != "lost":
        object.__setattr__(hand, "state", state_of_left)
    frame = PoseFrame("s", n, sent_timestamp_ns=now - (n + 1) * 1_000_000,
                      bridge_receive_ns=now - 500_000, bridge_publish_ns=now - 100_000,
                      hands=(hand,))
    return _Sample(encode_pose_frame(frame))


def test_a_summary_since_a_mark_counts_only_the_frames_after_it():
    monitor = PoseMonitor(_Session(), "s")
    for n in range(3):
        monitor._on_poses(_pose(n))
    mark = monitor.mark()
    for n in range(3, 5):
        monitor._on_poses(_pose(n, "tracked"))
    part, whole = monitor.summary(since=mark), monitor.summary()
    assert (part.frames_received, whole.frames_received) == (2, 5)
    assert part.states == {"tracked": 2} and whole.states == {"lost": 3, "tracked": 2}
    assert part.frames_tracking == 2 and part.frames_relabel == 0
    # frame n was sent n + 1 ms before its pose came: 4 and 5 ms after the mark, 1-5 ms in all
    assert 4.5 <= part.e2e_ms_p50 < 5.5 and 3.0 <= whole.e2e_ms_p50 < 4.0
    assert monitor.summary(since=monitor.mark()).frames_received == 0
    later = monitor.mark()
    monitor._on_poses(_pose(5))  # after the mark that ends the stretch: not in it
    between = monitor.summary(since=mark, until=later)
    assert between.frames_received == 2 and between.states == {"tracked": 2}
