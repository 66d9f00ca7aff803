"""SceneTracker on two-hand clouds of the shipped han2018 User 4 recording."""

from __future__ import annotations

import numpy as np

from bridge.tracking.hands import HandSplitter, SplitConfig
from bridge.tracking.scene import SceneTracker
from bridge.tracking.tracker import HandTracker, TrackerConfig

DT_NS = 4_166_667  # 240 Hz
BOTH = SplitConfig(sides=("left", "right"))


class PositionOracle:
    """A labeler that knows each hand's markers of the current frame by position."""

    def __init__(self) -> None:
        self.frame: dict[str, np.ndarray] = {}

    def label(self, points_mm, *, method, side, known=None):
        d = np.linalg.norm(points_mm[:, None] - self.frame[side][None], axis=2)
        d = np.where(np.isnan(d), np.inf, d)
        labels = np.where(d.min(axis=1) < 1e-6, d.argmin(axis=1), -1)
        return type("Result", (), {"labels": labels, "method": method})()


def replay(frames_by_side, config=None, split=BOTH):
    """Track the frames of both hands as one shuffled cloud; per frame, whether every point of
    every hand got its own label.
    """
    oracle = PositionOracle()
    trackers = {s: HandTracker(oracle.label, s, 19, config) for s in ("left", "right")}
    scene = SceneTracker(HandSplitter(split), trackers)
    rng = np.random.default_rng(0)
    right = []
    for f in range(len(frames_by_side["left"])):
        oracle.frame = {s: frames_by_side[s][f] for s in ("left", "right")}
        cloud = np.concatenate([oracle.frame["left"], oracle.frame["right"]])
        truth = [("left", i) for i in range(19)] + [("right", i) for i in range(19)]
        order = rng.permutation(len(cloud))
        cloud, truth = cloud[order], [truth[i] for i in order]
        got = {}
        for hand in scene.update(cloud, f * DT_NS):
            for idx, label in zip(hand.indices, hand.result.labels, strict=True):
                got[int(idx)] = (hand.side, int(label))
        right.append(all(got.get(i) == t for i, t in enumerate(truth)))
    return right


def test_both_hands_that_jumped_at_once_are_split_and_labeled_afresh(demo_frames):
    loop = {s: np.concatenate([f[-10:], f[:10]]) for s, f in demo_frames.items()}
    assert all(replay(loop))
    # without the split's jump test the old tracks claim the points at the jump: a marker of
    # one hand goes to the other and that frame is wrong
    no_jump = SplitConfig(sides=("left", "right"), jump_mm=1e6)
    assert not all(replay(loop, TrackerConfig(jump_mm=1e6), no_jump))
