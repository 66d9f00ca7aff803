"""SceneTracker on clouds of the shipped han2018 User 4 recording (one or two hands)."""

from __future__ import annotations

import numpy as np

from bridge.tracking.hands import HandSplitter, SplitConfig
from bridge.tracking.scene import SceneTracker
from bridge.tracking.tracker import HandTracker

DT_NS = 4_166_667  # 240 Hz
BOTH = SplitConfig(sides=("left", "right"))
NO_JUMP = SplitConfig(sides=("left", "right"), jump_mm=1e6)


class PositionOracle:
    """A labeler that knows each hand's markers of the current frame by position."""

    def __init__(self) -> None:
        self.frame: dict[str, np.ndarray] = {}
        self.calls = 0

    def label(self, points_mm, *, method, side, known=None):
        self.calls += 1
        d = np.linalg.norm(points_mm[:, None] - self.frame[side][None], axis=2)
        d = np.where(np.isnan(d), np.inf, d)
        labels = np.where(d.min(axis=1) < 1e-6, d.argmin(axis=1), -1)
        return type("Result", (), {"labels": labels, "method": method})()


def replay(frames_by_side, split=BOTH):
    """Track the frames of the hands as one shuffled cloud; per frame, whether every visible
    point of every hand got its own label; and the labeler's calls.
    """
    oracle = PositionOracle()
    sides = split.sides
    trackers = {s: HandTracker(oracle.label, s, 19) for s in sides}
    scene = SceneTracker(HandSplitter(split), trackers)
    rng = np.random.default_rng(0)
    right = []
    for f in range(len(frames_by_side[sides[0]])):
        oracle.frame = {s: frames_by_side[s][f] for s in sides}
        truth = [(s, i) for s in sides for i in range(19) if np.isfinite(oracle.frame[s][i, 0])]
        cloud = np.array([oracle.frame[s][i] for s, i in truth])
        order = rng.permutation(len(cloud))
        cloud, truth = cloud[order], [truth[i] for i in order]
        got = {}
        for hand in scene.update(cloud, f * DT_NS):
            for idx, label in zip(hand.indices, hand.result.labels, strict=True):
                got[int(idx)] = (hand.side, int(label))
        right.append(all(got.get(i) == t for i, t in enumerate(truth)))
    return right, oracle.calls


def test_both_hands_that_jumped_at_once_are_split_and_labeled_afresh(demo_frames):
    loop = {s: np.concatenate([f[-10:], f[:10]]) for s, f in demo_frames.items()}
    right, calls = replay(loop)
    assert all(right) and calls == 4  # each hand: the first frame and the jump
    # without the jump test the old tracks claim the points at the jump: a marker of one
    # hand goes to the other and that frame is wrong
    assert not all(replay(loop, NO_JUMP)[0])


def test_one_hand_that_jumped_is_relabeled_once_and_then_tracked(demo_frames):
    loop = {"right": np.concatenate([demo_frames["right"][-10:], demo_frames["right"][:10]])}
    right, calls = replay(loop, SplitConfig(sides=("right",)))
    assert all(right) and calls == 2
    # without it the few labels the gate still carries make a partial relabel whose
    # velocities throw the next frame off too: more relabels
    assert replay(loop, SplitConfig(sides=("right",), jump_mm=1e6))[1] > 2


def test_most_markers_of_a_hand_hidden_at_once_is_not_a_jump(demo_frames):
    frames = {s: f[:30].copy() for s, f in demo_frames.items()}
    frames["left"][20:, 4:16] = np.nan  # 12 of 19 hidden: the 7 left are where their track is
    right, calls = replay(frames)
    assert all(right) and calls == 2  # the first frame of each hand only


def test_a_labeler_error_in_a_deferred_relabel_resets_that_hand_only(demo_frames):
    from bridge.errors import InvalidFrame
    from bridge.tracking.tracker import TrackerConfig

    oracle = PositionOracle()
    fail = {"now": False}

    def label(points_mm, **kwargs):
        if fail["now"]:
            raise InvalidFrame("the labeler refuses this cloud")
        return oracle.label(points_mm, **kwargs)

    verdicts = {"left": True, "right": True}
    trackers = {s: HandTracker(label, s, 19, TrackerConfig(defer_confirmation=True),
                               check=lambda m, s=s: (verdicts[s], 1.0, None))
                for s in ("left", "right")}
    scene = SceneTracker(HandSplitter(NO_JUMP), trackers)
    for f in range(6):
        oracle.frame = {s: demo_frames[s][f] for s in ("left", "right")}
        verdicts["right"] = f < 5  # frame 5: the right hand's tracked labels are rejected
        cloud = np.concatenate([oracle.frame[s] for s in ("left", "right")])
        hands = scene.update(cloud[np.isfinite(cloud[:, 0])], f * DT_NS)
    assert [h.result.deferred for h in hands] == [False, True]
    fail["now"] = True
    assert scene.confirm() == {"right": None} and scene.errors == 1
    assert trackers["left"].is_tracking and not trackers["right"].is_tracking
    assert scene.confirm() == {} and scene.errors == 1  # nothing left
