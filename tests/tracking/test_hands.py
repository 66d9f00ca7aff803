"""HandSplitter on two-hand clouds made from the shipped han2018 User 4 left and right hands."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bridge.errors import TrackerConfigError
from bridge.labeling.corruption import mirror_x
from bridge.tracking.hands import HandSplitter, SplitConfig, components, side_from_triad

BOTH = SplitConfig(sides=("left", "right"))


def two_hands(demo_frames, f, rng, ghosts=()):
    """Shuffled cloud of frame f of both hands (+ ghosts); returns (points, side per point)."""
    left, right = demo_frames["left"][f], demo_frames["right"][f]
    pts = np.concatenate([left, right, np.reshape(ghosts, (-1, 3))])
    side = np.array(["left"] * len(left) + ["right"] * len(right) + ["none"] * len(ghosts))
    order = rng.permutation(len(pts))
    return pts[order], side[order]


@pytest.mark.parametrize("frame", [0, 75, 150, 299])
def test_two_new_hands_are_grouped_and_sided_by_position(
    markerset, demo_frames, frame
):
    pts, truth = two_hands(demo_frames, frame, np.random.default_rng(frame))
    hands = HandSplitter(BOTH).split(pts)
    assert sorted(hands) == ["left", "right"]
    for side, cluster in hands.items():
        assert set(cluster.indices.tolist()) == set(np.flatnonzero(truth == side).tolist())
        assert cluster.new


def test_every_frame_of_the_demo_splits_correctly(markerset, demo_frames):
    splitter = HandSplitter(BOTH)
    rng = np.random.default_rng(0)
    for f in range(0, 300, 3):
        pts, truth = two_hands(demo_frames, f, rng)
        hands = splitter.split(pts)
        assert all(np.all(truth[c.indices] == s) for s, c in hands.items()), f
        assert len(hands) == 2, f


def test_tracked_hands_claim_their_points_and_far_ghosts_join_none(markerset, demo_frames):
    ghosts = [[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0]]
    pts, truth = two_hands(demo_frames, 10, np.random.default_rng(1), ghosts)
    anchors = {"left": demo_frames["left"][9], "right": demo_frames["right"][9]}
    hands = HandSplitter(BOTH).split(pts, anchors)
    for side in ("left", "right"):
        assert set(hands[side].indices.tolist()) == set(np.flatnonzero(truth == side).tolist())
        assert not hands[side].new
    claimed = np.concatenate([c.indices for c in hands.values()])
    assert not np.isin(np.flatnonzero(truth == "none"), claimed).any()


def test_a_lost_hand_is_found_next_to_a_tracked_one_and_gets_the_other_side(demo_frames):
    pts, truth = two_hands(demo_frames, 20, np.random.default_rng(2))
    # the left hand is at +x here: position must not matter once the right one is tracked
    pts[truth == "left"] += [800.0, 0.0, 0.0]
    hands = HandSplitter(BOTH).split(pts, {"right": demo_frames["right"][19]})
    assert hands["left"].new and not hands["right"].new
    assert np.all(truth[hands["left"].indices] == "left")
    assert np.all(truth[hands["right"].indices] == "right")


def test_hands_that_jumped_claim_nothing_by_their_tracks_and_are_found_again(demo_frames):
    pts, truth = two_hands(demo_frames, 0, np.random.default_rng(5))  # the loop's first frame
    anchors = {"left": demo_frames["left"][299], "right": demo_frames["right"][299]}
    hands = HandSplitter(BOTH).split(pts, anchors)
    for side in ("left", "right"):
        assert hands[side].new
        assert set(hands[side].indices.tolist()) == set(np.flatnonzero(truth == side).tolist())
    # half of one hand hidden is no jump: the points left are where its track says
    hidden = np.flatnonzero(truth == "left")[:10]
    keep = np.setdiff1d(np.arange(len(pts)), hidden)
    anchors = {"left": demo_frames["left"][0], "right": demo_frames["right"][0]}
    hands = HandSplitter(BOTH).split(pts[keep], anchors)
    assert not hands["left"].new and not hands["right"].new


def test_hands_touching_are_cut_in_two(demo_frames):
    left, right = demo_frames["left"][0], demo_frames["right"][0]
    gap = np.nanmin(right[:, 0]) - np.nanmax(left[:, 0])
    moved = {"left": (left + [gap + 20.0, 0, 0])[None], "right": right[None]}
    pts, truth = two_hands(moved, 0, np.random.default_rng(3))
    hands = HandSplitter(BOTH).split(pts)
    for side in ("left", "right"):
        right_share = np.mean(truth[hands[side].indices] == side)
        assert right_share >= 0.8, (side, right_share)


def test_a_single_new_hand_takes_the_side_it_was_last_seen_on(demo_frames):
    right = demo_frames["right"][70]
    hands = HandSplitter(BOTH).split(right, {}, {"left": np.array([-2000.0, 0, 0]),
                                                 "right": np.nanmean(right, axis=0)})
    assert list(hands) == ["right"]
    far_left = right + [-5000.0, 0, 0]
    assert list(HandSplitter(BOTH).split(far_left)) == ["left"]  # no history: by position



def test_last_seen_may_be_a_function_called_only_when_a_hand_is_found_again(demo_frames):
    calls = []

    def last_seen() -> dict[str, np.ndarray]:
        calls.append(1)
        return {"left": np.array([-2000.0, 0, 0]), "right": np.nanmean(right, axis=0)}

    right = demo_frames["right"][70]
    hands = HandSplitter(BOTH).split(right, {}, last_seen)
    assert list(hands) == ["right"] and len(calls) == 1
    pts, _ = two_hands(demo_frames, 10, np.random.default_rng(1))
    anchors = {"left": demo_frames["left"][9], "right": demo_frames["right"][9]}
    HandSplitter(BOTH).split(pts, anchors, last_seen)  # both tracked: nobody asks
    assert len(calls) == 1

def test_a_fingertip_cut_off_by_occlusion_joins_its_hand(demo_frames):
    frame = demo_frames["right"][90].copy()
    frame[[4, 5, 6]] = np.nan  # IndexMCP, IndexPIP hidden: IndexTip may be far from the rest
    frame[6] = frame[np.nanargmax(frame[:, 0])] + [70.0, 0.0, 0.0]  # 70 mm from the nearest
    pts = frame[np.isfinite(frame[:, 0])]
    hands = HandSplitter(SplitConfig(sides=("right",), link_mm=30.0)).split(pts)
    assert len(hands["right"].indices) == 17


def test_one_configured_hand_takes_every_point_near_it(markerset, demo_frames):
    frame = demo_frames["right"][40].copy()
    frame[list(markerset.triad_indices)] = np.nan
    pts = frame[np.isfinite(frame[:, 0])]
    hands = HandSplitter(SplitConfig(sides=("right",))).split(pts)
    assert len(hands["right"].indices) == 16 and hands["right"].new


def test_left_direction_is_configurable(demo_frames):
    pts, truth = two_hands(demo_frames, 50, np.random.default_rng(4))
    config = SplitConfig(sides=("left", "right"), left_direction=(1.0, 0, 0))
    hands = HandSplitter(config).split(pts)
    assert np.all(truth[hands["left"].indices] == "right")  # configured the other way round


def test_mirrored_right_hand_reads_as_left(markerset, demo_frames):
    right = demo_frames["right"][60]
    tri = markerset.triad_indices
    everyone = np.arange(19)
    assert side_from_triad(right, tri, everyone) == "right"
    assert side_from_triad(mirror_x(right), tri, everyone) == "left"
    assert side_from_triad(right, tri, everyone, right_sign=-1) == "left"


@pytest.mark.parametrize("kwargs", [
    {"sides": ()}, {"sides": ("left", "left")}, {"sides": ("up",)},
    {"track_gate_mm": -1.0}, {"jump_mm": 0.0}, {"min_points": 2}, {"max_points": 6},
    {"left_direction": (0.0, 0.0, 0.0)}, {"left_direction": (1.0, 0.0)},
])
def test_bad_split_config_is_rejected(kwargs):
    with pytest.raises(TrackerConfigError):
        SplitConfig(**kwargs)


def test_hands_that_jumped_away_from_their_tracks_are_found_again_at_once(demo_frames):
    pts, truth = two_hands(demo_frames, 0, np.random.default_rng(6))
    anchors = {"left": demo_frames["left"][0] + 500.0, "right": demo_frames["right"][0] + 500.0}
    hands = HandSplitter(BOTH).split(pts, anchors)
    assert sorted(hands) == ["left", "right"] and all(c.new for c in hands.values())
    for side in ("left", "right"):
        assert np.all(truth[hands[side].indices] == side)


def test_new_hands_take_their_side_from_their_shape(demo_frames):
    """With a side function (Labeler.sides_of), two new hands get their sides from their shape,
    whatever left_direction says; an ambiguous shape falls back to the direction rule.
    """
    left, right = demo_frames["left"][0], demo_frames["right"][0]
    pts = np.concatenate([left, right])
    n = len(left)

    def by_truth(clouds):  # the side of the hand each cloud comes from, with a clear margin
        return [("left" if (c == left[0]).all(axis=1).any() else "right", 2.0) for c in clouds]

    wrong_way = SplitConfig(sides=("left", "right"), left_direction=(1.0, 0.0, 0.0))
    hands = HandSplitter(wrong_way, side_fn=by_truth).split(pts)
    assert set(hands["left"].indices) == set(range(n))
    assert set(hands["right"].indices) == set(range(n, 2 * n))
    # no side function, or side_from="direction": the (wrong) direction decides
    for splitter in (HandSplitter(wrong_way),
                     HandSplitter(dataclasses.replace(wrong_way, side_from="direction"),
                                  side_fn=by_truth)):
        assert set(splitter.split(pts)["right"].indices) == set(range(n))
    # an ambiguous shape: the direction decides
    unsure = HandSplitter(wrong_way, side_fn=lambda clouds: [("left", 1.01)] * len(clouds))
    assert set(unsure.split(pts)["right"].indices) == set(range(n))
    with pytest.raises(TrackerConfigError, match="side_from"):
        SplitConfig(side_from="magic")


@pytest.mark.parametrize("seed", range(5))
def test_components_match_scipy(seed):
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 400, (45, 3))
    adjacent = np.linalg.norm(pts[:, None] - pts[None], axis=2) <= 60.0
    n, expected = connected_components(adjacent, directed=False)
    got = components(adjacent)
    assert 1 < n < len(pts)  # some points linked, some apart
    np.testing.assert_array_equal(got, expected)
