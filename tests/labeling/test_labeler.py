"""The Labeler with the shipped models on User 4 frames (a user the models never saw)."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from bridge.errors import InvalidFrame, ModelError
from bridge.labeling import Labeler
from bridge.labeling.corruption import mirror_x, occlude, unlabeled_cloud
from bridge.labeling.projection import pca_frames

MODELS = Path(__file__).resolve().parents[2] / "models"


def accuracy(labeler, frames, method, occluded=0, n_ghosts=0, seed=0):
    rng = np.random.default_rng(seed)
    right = total = 0
    for f in frames:
        pts, truth = unlabeled_cloud(occlude(f, occluded, rng), n_ghosts, rng)
        labels = labeler.label(pts, method).labels
        right += (labels == truth)[truth >= 0].sum()
        total += (truth >= 0).sum()
    return right / total


@pytest.mark.parametrize(("method", "floor"), [("palmp", 0.97), ("pca", 0.9), ("multi", 0.9)])
def test_accuracy_on_an_unseen_user(labeler, user4_frames, method, floor):
    assert accuracy(labeler, user4_frames[::15], method) >= floor


def test_palmp_with_occlusion_and_ghosts(labeler, user4_frames):
    assert accuracy(labeler, user4_frames[::20], "palmp", occluded=3) >= 0.9
    assert accuracy(labeler, user4_frames[::20], "palmp", n_ghosts=2) >= 0.9


def test_a_left_hand_is_labeled_like_its_mirror_image(labeler, user4_frames):
    rng = np.random.default_rng(1)
    pts, _ = unlabeled_cloud(user4_frames[7], 0, rng)
    right = labeler.label(pts, "palmp", side="right")
    left = labeler.label(mirror_x(pts), "palmp", side="left")
    np.testing.assert_array_equal(left.labels, right.labels)


def test_label_many_matches_label(labeler, user4_frames):
    rng = np.random.default_rng(2)
    clouds = [unlabeled_cloud(f, 1, rng)[0] for f in user4_frames[:4]]
    for method in ("pca", "palmp", "multi"):
        many = labeler.label_many(clouds, method)
        for c, r in zip(clouds, many):
            np.testing.assert_array_equal(r.labels, labeler.label(c, method).labels)


def test_non_finite_points_stay_unlabeled_and_the_rest_is_labeled(labeler, user4_frames):
    pts = user4_frames[0].copy()
    pts[3] = np.nan
    pts[5, 1] = np.inf
    r = labeler.label(pts, "palmp")
    assert r.labels[3] == -1 and r.labels[5] == -1
    assert (r.labels[np.r_[0:3, 4, 6:19]] == np.r_[0:3, 4, 6:19]).mean() > 0.9


def test_degenerate_inputs_have_defined_results(labeler, user4_frames):
    empty = labeler.label(np.empty((0, 3)), "palmp")
    assert empty.labels.shape == (0,) and empty.method == "none"
    few = labeler.label(user4_frames[0][:3], "multi")
    np.testing.assert_array_equal(few.labels, -1)
    dup = labeler.label(np.concatenate([user4_frames[0], user4_frames[0][:4]]), "palmp")
    used = dup.labels[dup.labels >= 0]
    assert len(used) == len(set(used)) <= 19


def test_forty_points_get_at_most_one_point_per_label(labeler, user4_frames):
    rng = np.random.default_rng(3)
    pts, truth = unlabeled_cloud(user4_frames[10], 21, rng)
    assert len(pts) == 40
    r = labeler.label(pts, "palmp")
    used = r.labels[r.labels >= 0]
    assert len(used) == len(set(used))


def test_bad_shapes_and_sizes_are_rejected(labeler):
    with pytest.raises(InvalidFrame, match="500 points"):
        labeler.label(np.zeros((500, 3)))
    with pytest.raises(InvalidFrame, match="shape"):
        labeler.label(np.zeros((19, 2)))
    with pytest.raises(ValueError, match="unknown labeling method"):
        labeler.label(np.zeros((19, 3)), method="vgg")
    with pytest.raises(ValueError, match="side"):
        labeler.label(np.zeros((19, 3)), side="up")


def test_known_labels_are_kept(labeler, user4_frames):
    pts = user4_frames[0]
    known = np.full(19, -1)
    known[:5] = [0, 1, 2, 3, 4]
    r = labeler.label(pts, "palmp", known=known)
    np.testing.assert_array_equal(r.labels[:5], [0, 1, 2, 3, 4])
    with pytest.raises(InvalidFrame, match="distinct"):
        labeler.label(pts, known=np.r_[[1, 1], np.full(17, -1)])


def test_a_tracked_hand_with_its_triad_known_gets_one_palmp_view(labeler, user4_frames,
                                                                  markerset):
    """Known triad labels give the PalmP frame directly: no PCA view, no triad search, and
    the markers still to label come out as from scratch.
    """
    tri = list(markerset.triad_indices)
    rng = np.random.default_rng(3)
    right = total = 0
    for f in user4_frames[:40]:
        pts, truth = unlabeled_cloud(f, 0, rng)
        known = np.where(np.isin(truth, tri + [0, 4, 7]), truth, -1)
        labeler.times.reset()
        r = labeler.label(pts, "palmp", known=known)
        assert labeler.times.views == 1
        pending = known < 0
        right += (r.labels == truth)[pending].sum()
        total += pending.sum()
    assert right / total > 0.98


def test_two_known_triad_labels_and_the_point_that_completes_their_triangle_suffice(
    labeler, user4_frames, markerset
):
    """With one triad label unknown (the shape test doubted it), the one point whose side
    lengths complete the known two's triangle is the third: one PalmP view, as with all three.
    """
    tri = list(markerset.triad_indices)
    rng = np.random.default_rng(4)
    for f in user4_frames[:40]:
        pts, truth = unlabeled_cloud(f, 0, rng)
        known = np.where(np.isin(truth, tri[1:]), truth, -1)
        labeler.times.reset()
        r = labeler.label(pts, "palmp", known=known)
        assert labeler.times.views == 1
        assert (r.labels[truth == tri[0]] == tri[0]).all()
    hidden = user4_frames[0].copy()
    hidden[tri[0]] = np.nan  # no point completes it: the PCA view and the search first
    pts, truth = unlabeled_cloud(hidden, 0, rng)
    labeler.times.reset()
    labeler.label(pts, "palmp", known=np.where(np.isin(truth, tri[1:]), truth, -1))
    assert labeler.times.views >= 2


def test_a_tracked_hand_with_a_triad_marker_hidden_gets_no_multi_views(labeler, user4_frames,
                                                                       markerset):
    """From scratch a hidden triad marker brings Multi's 20 views in; with known labels the
    PCA and PalmP views place the few markers still to label.
    """
    tri = list(markerset.triad_indices)
    rng = np.random.default_rng(7)
    right = total = 0
    for f in user4_frames[:40]:
        frame = f.copy()
        frame[tri[2]] = np.nan
        pts, truth = unlabeled_cloud(frame, 0, rng)
        labeler.times.reset()
        labeler.label(pts, "palmp")
        assert labeler.times.views >= 1 + len(labeler.multi_directions)
        known = np.where(np.isin(truth, [1, 5, 8, 11, 14]), -1, truth)  # five reappear
        labeler.times.reset()
        r = labeler.label(pts, "palmp", known=known)
        assert labeler.times.views < len(labeler.multi_directions)
        pending = known < 0
        right += (r.labels == truth)[pending].sum()
        total += pending.sum()
    assert right / total > 0.97


def test_missing_or_foreign_models_are_refused(tmp_path):
    with pytest.raises(ModelError, match="missing models"):
        Labeler.from_models(tmp_path)
    for f in MODELS.glob("*.onnx"):
        shutil.copy(f, tmp_path)
        card = json.loads(f.with_suffix(".json").read_text())
        card["markerset"] = "other"
        (tmp_path / f.with_suffix(".json").name).write_text(json.dumps(card))
    with pytest.raises(ModelError, match="marker set 'other'"):
        Labeler.from_models(tmp_path)


def test_side_of_tells_left_from_right_by_geometry(labeler, demo_frames):
    rng = np.random.default_rng(4)
    for side in ("left", "right"):
        for f in demo_frames[side][::60]:
            pts, _ = unlabeled_cloud(f, 1, rng)
            got, margin = labeler.side_of(pts)
            assert got == side and margin > 1.0
    assert labeler.side_of(np.zeros((2, 3))) == ("right", 1.0)


def test_sides_of_tests_several_hands_in_one_batch_as_side_of_does_each(labeler, demo_frames):
    rng = np.random.default_rng(6)
    for k in range(0, 300, 75):
        clouds = [unlabeled_cloud(demo_frames[s][k], 1, rng)[0] for s in ("left", "right")]
        labeler.times.reset()
        both = labeler.sides_of(clouds)
        assert labeler.times.views == 4  # each cloud as a right and as a left hand, one batch
        assert [s for s, _ in both] == ["left", "right"]
        for cloud, (side, margin) in zip(clouds, both):
            # the same side; the margin within a few per cent: PCA's int8 layers scale their
            # activations per call, so a batch's predictions move a little with its members
            alone = labeler.side_of(cloud)
            assert alone[0] == side and abs(alone[1] - margin) < 0.1 * margin


def side_tested(labeler, demo_frames, step, seed):
    """(side, points) of every step-th demo frame of each hand, after labeler.side_of ran on
    the points (and found the side); the labeler keeps that test's PCA views.
    """
    rng = np.random.default_rng(seed)
    for side in ("left", "right"):
        for f in demo_frames[side][::step]:
            pts, _ = unlabeled_cloud(f, 0, rng)
            assert labeler.side_of(pts)[0] == side
            yield side, pts


def test_palmp_after_side_of_reuses_its_pca_view_with_the_same_labels(demo_frames):
    fresh, reused = Labeler.from_models(MODELS), Labeler.from_models(MODELS)
    for side, pts in side_tested(reused, demo_frames, 50, 5):
        fresh.times.reset()
        reused.times.reset()
        want, got = fresh.label(pts, "palmp", side), reused.label(pts, "palmp", side)
        assert reused.times.views == fresh.times.views - 1  # the PCA view was kept
        np.testing.assert_array_equal(got.labels, want.labels)
        reused.times.reset()
        reused.label(pts, "palmp", side)  # used once: a second search runs its own
        assert reused.times.views == fresh.times.views


def test_pca_after_side_of_reuses_its_view_and_leaves_it_for_palmp(demo_frames):
    fresh, reused = Labeler.from_models(MODELS), Labeler.from_models(MODELS)
    for side, pts in side_tested(reused, demo_frames, 75, 6):
        reused.times.reset()
        got = reused.label(pts, "pca", side)
        assert reused.times.views == 0  # the side test's view, no inference
        np.testing.assert_array_equal(got.labels, fresh.label(pts, "pca", side).labels)
        reused.label(pts, "palmp", side)
        assert reused.times.views == 1  # still kept: PalmP runs only its own view
        known = np.where(got.labels == 0, 0, -1)
        reused.times.reset()
        reused.label(pts, "pca", side, known=known)  # known labels: a view of its own
        assert reused.times.views == 1


def test_palmp_without_a_triad_falls_back_to_multi(labeler, user4_frames, markerset):
    rng = np.random.default_rng(5)
    right = total = 0
    for frame in user4_frames[::60]:
        frame = frame.copy()
        frame[list(markerset.triad_indices)] = np.nan  # the back-of-hand triad is occluded
        pts, truth = unlabeled_cloud(frame, 0, rng)
        labeler.times.reset()
        r = labeler.label(pts, "palmp")
        assert labeler.times.views >= 1 + len(labeler.multi_directions)  # PCA + Multi's views
        right += (r.labels == truth).sum()
        total += len(truth)
    assert right / total > 0.75


def test_multi_vote_fusion_beats_the_single_cheapest_view(user4_frames):
    frames = user4_frames[::3]
    vote = Labeler.from_models(MODELS, multi_fusion="vote")
    cheapest = Labeler.from_models(MODELS, multi_fusion="cost")
    assert accuracy(vote, frames, "multi", occluded=3) > accuracy(cheapest, frames, "multi",
                                                                   occluded=3)
    with pytest.raises(ValueError, match="multi_fusion"):
        Labeler.from_models(MODELS, multi_fusion="mean")


def test_palmp_estimates_an_occluded_triad_marker_from_the_pca_view(labeler, user4_frames,
                                                                    markerset):
    tri = list(markerset.triad_indices)
    rng = np.random.default_rng(6)
    errors = []
    for truth in user4_frames[::50]:
        frame = truth.copy()
        frame[tri[1]] = np.nan
        pts, _ = unlabeled_cloud(frame, 0, rng)
        c = labeler._prepare(pts, "right", None)
        labeler._views([c], "pca", [pca_frames(c.points[None])], "pca", keep_prediction=True)
        hyps = labeler._triad_hypotheses(c, markerset.triad_indices)
        assert c.triad_doubtful and hyps
        estimated, frame_points = hyps[0]
        np.testing.assert_allclose(estimated[[0, 2]], truth[tri][[0, 2]])  # the seen ones
        np.testing.assert_array_equal(frame_points[-1], estimated[1])  # orients the frame too
        errors.append(np.linalg.norm(estimated[1] - truth[tri[1]]))
    assert np.median(errors) < 6.0  # mm: where the PCA network puts the hidden marker


def test_the_estimated_triad_alone_needs_no_triad_search(labeler, user4_frames, markerset,
                                                         monkeypatch):
    tri = list(markerset.triad_indices)
    frame = user4_frames[0].copy()
    frame[tri[1]] = np.nan
    pts, _ = unlabeled_cloud(frame, 0, np.random.default_rng(6))
    c = labeler._prepare(pts, "right", None)
    labeler._views([c], "pca", [pca_frames(c.points[None])], "pca", keep_prediction=True)

    def search(*_):
        raise AssertionError("searched although the estimate was the one hypothesis kept")

    monkeypatch.setattr(labeler, "_triad_indices", search)
    assert labeler.triad_hypotheses == 1
    hyps = labeler._triad_hypotheses(c, markerset.triad_indices)
    assert c.triad_doubtful and len(hyps) == 1
    monkeypatch.setattr(labeler, "triad_hypotheses", 2)  # wanting more, the search runs
    with pytest.raises(AssertionError, match="searched"):
        labeler._triad_hypotheses(c, markerset.triad_indices)


def test_palmp_labels_again_without_the_points_a_first_pass_left_unlabeled(labeler,
                                                                           user4_frames):
    plain = Labeler.from_models(MODELS, ghost_pass=False)
    rng = np.random.default_rng(7)
    pts, _ = unlabeled_cloud(user4_frames[11], 2, rng)  # 21 points, 19 labels
    views = []
    for lab in (labeler, plain):
        lab.times.reset()
        lab.label(pts, "palmp")
        views.append(lab.times.views)
    assert views[0] > views[1]  # the second pass ran
    clean, _ = unlabeled_cloud(user4_frames[11], 0, rng)  # 19 points: no second pass
    for lab in (labeler, plain):
        lab.times.reset()
        lab.label(clean, "palmp")
    assert labeler.times.views == plain.times.views
    frames = user4_frames[::6]
    assert accuracy(labeler, frames, "palmp", n_ghosts=2) >= accuracy(plain, frames, "palmp",
                                                                      n_ghosts=2)


def test_duplicate_triad_points_with_one_triad_marker_hidden_are_labeled(labeler, user4_frames,
                                                                       markerset):
    tri = list(markerset.triad_indices)
    frame = user4_frames[0].copy()
    frame[tri[2]] = np.nan
    pts = frame[np.isfinite(frame[:, 0])]
    pts = np.concatenate([pts, pts[[tri[0]]], pts[[tri[0]]]])  # a triad marker three times
    r = labeler.label(pts, "palmp")
    assert r.labels.shape == (len(pts),) and np.isfinite(r.cost_mm2)
    used = r.labels[r.labels >= 0]
    assert len(used) == len(set(used.tolist()))
    # the seen two at one place: no circle to put the third on, a finite guess all the same
    assert np.isfinite(labeler._third_triad_marker(np.zeros((3, 3)), 2, np.ones(3))).all()


def test_hands_half_or_twice_as_large_get_the_same_labels(labeler, user4_frames):
    # the gate is in hand radii, as the networks' errors are in image units: a point 30 mm
    # from a hidden marker gets its label at every hand size (a 40 mm gate: not at 2x)
    for frame in user4_frames[::30]:
        pts = frame - np.nanmean(frame, axis=0)
        pts[18] += [0.0, 0.0, 30.0]
        for method in ("pca", "multi"):
            labels = labeler.label(pts, method).labels
            assert labels[18] == 18
            for scale in (0.5, 2.0):
                np.testing.assert_array_equal(labeler.label(pts * scale, method).labels, labels)


def test_the_ghost_pass_tries_each_unlabeled_point_for_its_nearest_labeled_one():
    from bridge.labeling.labeler import LabelResult, _Cloud, _ghost_free_subsets

    pts = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0], [0, 0, 100], [101, 0, 0], [0, 0, 130]])
    c = _Cloud(pts, np.arange(6), None, 40.0)
    c.best = LabelResult(np.array([0, 1, 2, 3, -1, -1]), 0.0, "palmp")
    subsets = [s.tolist() for s in _ghost_free_subsets(c)]
    assert subsets == [[0, 1, 2, 3], [0, 4, 2, 3], [0, 1, 2, 5]]  # nearest exchange first


def test_exchanges_and_the_shape_cost_give_ghosts_fewer_labels(labeler, user4_frames,
                                                               monkeypatch):
    from bridge.labeling import labeler as module

    def right_frames():
        right = 0
        for i in range(0, len(user4_frames), 3):
            pts, truth = unlabeled_cloud(user4_frames[i], 2, np.random.default_rng(i))
            right += (labeler.label(pts, "palmp").labels == truth).all()
        return right

    with_both = right_frames()
    monkeypatch.setattr(module, "MAX_EXCHANGES", 0)
    monkeypatch.setattr(module, "SHAPE_WEIGHT", 0.0)
    assert with_both > right_frames()  # 179 against 172 of 200 frames
