import numpy as np
import pytest

from bridge.labeling.matching import hand_radius_mm, match


def cloud(rng, n=19):
    return rng.uniform(-80, 80, size=(n, 3))


def test_exact_predictions_label_a_shuffled_cloud():
    rng = np.random.default_rng(0)
    pred = cloud(rng)
    order = rng.permutation(19)
    m = match(pred, pred[order] + rng.normal(scale=1.0, size=(19, 3)))
    np.testing.assert_array_equal(m.labels, order)


def test_missing_markers_fewer_points_than_labels():
    rng = np.random.default_rng(1)
    pred = cloud(rng)
    keep = np.array([3, 7, 11, 0])
    m = match(pred, pred[keep])
    np.testing.assert_array_equal(m.labels, keep)
    assert m.cost_mm2 == 0.0


def test_ghosts_stay_unlabeled():
    rng = np.random.default_rng(2)
    pred = cloud(rng)
    ghosts = pred[:3] + 200.0  # far from every prediction
    m = match(pred, np.concatenate([pred, ghosts]))
    np.testing.assert_array_equal(m.labels[:19], np.arange(19))
    np.testing.assert_array_equal(m.labels[19:], -1)


def test_gate_rejects_absurd_matches():
    pred = np.zeros((19, 3))
    pred[:, 0] = np.arange(19) * 100.0
    far = np.array([[0.0, 500.0, 0.0]])
    m = match(pred, far, gate_mm=30.0)
    assert m.labels[0] == -1
    assert m.cost_mm2 == 30.0**2


def test_known_labels_are_kept_and_others_assigned_around_them():
    rng = np.random.default_rng(3)
    pred = cloud(rng)
    pts = pred.copy()
    known = np.full(19, -1)
    known[0] = 5  # a tracker insists point 0 is marker 5 (it is marker 0)
    m = match(pred, pts, known=known)
    assert m.labels[0] == 5
    assert 5 not in m.labels[1:]
    assert len(set(m.labels[m.labels >= 0])) == (m.labels >= 0).sum()


def test_empty_cloud():
    m = match(np.zeros((19, 3)), np.empty((0, 3)))
    assert m.labels.shape == (0,) and m.cost_mm2 == 0.0


def test_hand_radius_scales_with_the_hand_and_ignores_a_far_ghost():
    rng = np.random.default_rng(4)
    pts = cloud(rng)
    r = hand_radius_mm(pts)
    assert hand_radius_mm(1.5 * pts) == pytest.approx(1.5 * r)
    assert hand_radius_mm(np.concatenate([pts, [[1e4, 0.0, 0.0]]])) == pytest.approx(r, rel=0.2)
    assert hand_radius_mm(np.zeros((5, 3))) == 1.0
