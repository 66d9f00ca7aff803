"""Replay: shuffled unlabeled clouds whose truth reconstructs the recordings exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.errors import MissingMarkers, SourceError
from bridge.markerset import default_markerset
from bridge.recordings import Recording, load_recording
from bridge.sources import MarkerSource, ReplayConfig, ReplaySource

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
LEFT = FIXTURES / "han2018_user1_seq10_left_8frames.trc"
RIGHT = FIXTURES / "han2018_user1_seq10_right_8frames.trc"


def _rebuild(frame, n_hands: int) -> np.ndarray:
    """(n_hands, 19, 3) from a SourceFrame's truth, NaN where a marker is absent."""
    out = np.full((n_hands, 19, 3), np.nan)
    real = frame.truth_labels >= 0
    out[frame.truth_hand[real], frame.truth_labels[real]] = frame.points_mm[real]
    return out


def test_is_a_marker_source() -> None:
    src = ReplaySource.from_paths([RIGHT])
    assert isinstance(src, MarkerSource)
    assert src.rate_hz == 120.0 and not src.self_paced and src.hand_sides == ("right",)


def test_one_hand_truth_reconstructs_the_recording() -> None:
    rec = load_recording(RIGHT).in_markerset(default_markerset())
    frames = list(ReplaySource.from_paths([RIGHT]))
    assert [f.frame_number for f in frames] == list(range(8))
    assert [f.timestamp_ns for f in frames] == [round(i * 1e9 / 120) for i in range(8)]
    for f, expected in zip(frames, rec, strict=True):
        assert f.points_mm.shape == (19, 3) and (f.truth_hand == 0).all()
        np.testing.assert_array_equal(_rebuild(f, 1)[0], expected)
    # shuffled: the order differs from marker-set order in some frame
    assert any((f.truth_labels != np.arange(19)).any() for f in frames)


def test_two_hands_merge_without_moving_han2018_hands() -> None:
    left = load_recording(LEFT).in_markerset(default_markerset())
    right = load_recording(RIGHT).in_markerset(default_markerset())
    src = ReplaySource.from_paths([LEFT, RIGHT])
    assert src.hand_sides == ("left", "right")
    for f, lh, rh in zip(src, left, right, strict=True):
        assert len(f.points_mm) == 38
        both = _rebuild(f, 2)
        np.testing.assert_array_equal(both[0], lh)
        np.testing.assert_array_equal(both[1], rh)  # ~310 mm apart: no offset


def test_overlapping_hands_are_pulled_apart() -> None:
    rec = load_recording(RIGHT)
    src = ReplaySource([rec, rec], ReplayConfig(hand_separation_mm=300.0))
    f = next(iter(src))
    both = _rebuild(f, 2)
    shift = both[1] - both[0]
    np.testing.assert_allclose(shift, np.broadcast_to([300.0, 0, 0], shift.shape), atol=1e-9)


def test_nan_markers_are_absent() -> None:
    rec = load_recording(RIGHT)
    frames = rec.frames.copy()
    frames[3, [2, 7]] = np.nan
    src = ReplaySource([Recording(frames, rec.names, 120.0, side="right")])
    f = list(src)[3]
    assert len(f.points_mm) == 17 and not {2, 7} & set(f.truth_labels.tolist())
    assert np.isfinite(f.points_mm).all()


def test_ghosts_are_labeled_minus_one() -> None:
    f = next(iter(ReplaySource.from_paths([RIGHT], ReplayConfig(ghosts=3))))
    assert len(f.points_mm) == 22
    assert (f.truth_labels == -1).sum() == 3 and (f.truth_hand[f.truth_labels == -1] == -1).all()


def test_lasting_ghosts_follow_their_marker_or_keep_their_place() -> None:
    rec = load_recording(RIGHT)
    cfg = ReplayConfig(ghosts=2, ghost_life_frames=40, shuffle=False, seed=3)
    frames = list(ReplaySource([rec], cfg))
    near = np.array([f.points_mm[-2] for f in frames])  # unshuffled: the near ghost, then far
    far = np.array([f.points_mm[-1] for f in frames])
    assert all((f.truth_labels[-2:] == -1).all() for f in frames)
    truth = rec.in_markerset(default_markerset())

    def runs(same):  # lengths of the runs of frames where `same` holds frame to frame
        edges = np.flatnonzero(np.concatenate([[True], ~same, [True]]))
        return np.diff(edges)

    far_runs = runs((far[1:] == far[:-1]).all(axis=1))
    offsets = near[:, None, :] - truth  # (F, M, 3): the near ghost from every marker
    kept = np.isclose(offsets[1:], offsets[:-1], atol=1e-9).all(axis=2).any(axis=1)
    near_runs = runs(kept)
    for r in (far_runs, near_runs):
        assert r.max() <= 40 and r.mean() > 5  # they last, and not longer than their life
    dist = np.linalg.norm(offsets, axis=2).min(axis=1)
    assert (dist >= 4.0 - 1e-9).all() and (dist <= 25.0 + 1e-9).all()
    one = list(ReplaySource([rec], ReplayConfig(ghosts=2, shuffle=False, seed=3)))
    assert runs((np.array([f.points_mm[-1] for f in one])[1:] ==
                 np.array([f.points_mm[-1] for f in one])[:-1]).all(axis=1)).max() == 1


def test_lasting_ghosts_wait_for_markers_to_appear() -> None:
    rec = load_recording(RIGHT)
    frames = rec.frames.copy()
    frames[:3] = np.nan  # nothing seen in the first three frames
    src = ReplaySource([Recording(frames, rec.names, 120.0, side="right")],
                       ReplayConfig(ghosts=2, ghost_life_frames=10))
    out = list(src)
    assert all(len(f.points_mm) == 0 for f in out[:3])
    assert all(len(f.points_mm) == 21 and np.isfinite(f.points_mm).all() for f in out[3:])


def test_occlusion_bursts_last_5_to_60_frames() -> None:
    rec = load_recording(RIGHT)
    long = Recording(np.tile(rec.frames, (60, 1, 1)), rec.names, 120.0, side="right")  # 480
    cfg = ReplayConfig(occlusion_bursts=True, occlusion_rate_hz=10.0, seed=1)
    hidden = np.array([np.isnan(_rebuild(f, 1)[0, :, 0]) for f in ReplaySource([long], cfg)])
    assert 0.01 < hidden.mean() < 0.3
    runs = []
    for m in range(19):
        col = np.concatenate([[False], hidden[:, m], [False]]).astype(int)
        starts, ends = np.flatnonzero(np.diff(col) == 1), np.flatnonzero(np.diff(col) == -1)
        runs += [(e - s, e == len(hidden)) for s, e in zip(starts, ends, strict=True)]
    # seeded: no burst of this run follows another of the same marker back to back
    assert len(runs) > 20
    assert all(5 <= n <= 60 for n, cut in runs if not cut), runs


def test_seeded_and_repeatable() -> None:
    cfg = ReplayConfig(ghosts=2, occlusion_bursts=True, seed=7)
    src = ReplaySource.from_paths([LEFT, RIGHT], cfg)
    a, b = list(src), list(src)
    other = list(ReplaySource.from_paths([LEFT, RIGHT], ReplayConfig(ghosts=2, seed=8)))
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.points_mm, y.points_mm)
    assert any(not np.array_equal(x.points_mm, y.points_mm) for x, y in zip(a, other, strict=True))


def test_loop_keeps_counting() -> None:
    src = ReplaySource.from_paths([RIGHT], ReplayConfig(loop=True))
    it = iter(src)
    frames = [next(it) for _ in range(20)]
    assert [f.frame_number for f in frames] == list(range(20))
    np.testing.assert_array_equal(_rebuild(frames[8], 1), _rebuild(frames[0], 1))


def test_resampled_replay_moves_the_hands_at_their_recorded_speed() -> None:
    cfg = ReplayConfig(shuffle=False, resample_hz=240.0)
    src = ReplaySource.from_paths([LEFT, RIGHT], cfg)
    assert src.rate_hz == 240.0 and len(src) == 15  # 8 frames at 120 Hz: 7 gaps, 14 halves
    frames = list(src)
    recorded = list(ReplaySource.from_paths([LEFT, RIGHT], ReplayConfig(shuffle=False)))
    np.testing.assert_array_equal(_rebuild(frames[2], 2), _rebuild(recorded[1], 2))
    halfway = (_rebuild(recorded[0], 2) + _rebuild(recorded[1], 2)) / 2.0
    np.testing.assert_allclose(_rebuild(frames[1], 2), halfway)
    assert frames[1].timestamp_ns == round(1e9 / 240.0)


def test_recordings_of_different_rates_merge_once_resampled() -> None:
    r = load_recording(RIGHT)
    other = Recording(r.frames, r.names, 100.0, side="left")
    src = ReplaySource([r, other], ReplayConfig(resample_hz=240.0))
    assert src.rate_hz == 240.0 and len(src) == 15  # the shorter: 8 frames at 120 Hz


@pytest.mark.parametrize(
    "make,match",
    [
        (lambda r: ReplaySource([]), "one or two recordings"),
        (lambda r: ReplaySource([r, r, r]), "one or two recordings"),
        (lambda r: ReplaySource([Recording(r.frames, r.names, 120.0)]), "cannot tell the side"),
        (lambda r: ReplaySource([r, Recording(r.frames, r.names, 100.0, side="left")]),
         "different frame rates"),
        (lambda r: ReplayConfig(burst_frames=(10, 5)), "burst_frames"),
        (lambda r: ReplayConfig(ghosts=-1), "must be >= 0"),
        (lambda r: ReplayConfig(ghost_life_frames=0), "ghost_life_frames"),
        (lambda r: ReplayConfig(resample_hz=0.0), "resample_hz must be positive"),
    ],
)  # fmt: skip
def test_bad_setups(make, match: str) -> None:
    with pytest.raises(SourceError, match=match):
        make(load_recording(RIGHT))


def test_missing_markers_are_named() -> None:
    rec = load_recording(RIGHT)
    short = Recording(rec.frames[:, :-1], rec.names[:-1], 120.0, side="right")
    with pytest.raises(MissingMarkers, match="BackHand3"):
        ReplaySource([short])
