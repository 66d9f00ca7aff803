import numpy as np

from bridge.labeling.shape import Z2_CAP, ShapePrior
from bridge.markerset import Marker, MarkerSet, default_markerset


def test_a_marker_exchanged_for_a_nearby_ghost_costs_more_than_the_true_labels(user4_frames):
    prior = ShapePrior.of(default_markerset())
    rng = np.random.default_rng(0)
    worse = []
    for frame in user4_frames[::10]:
        labels = np.arange(19)
        k = rng.integers(19)
        direction = rng.normal(size=3)
        ghost = frame[k] + 15.0 * direction / np.linalg.norm(direction)  # mm
        pts = np.concatenate([frame, ghost[None]])
        exchanged = np.append(labels, k)
        exchanged[k] = -1
        true = prior.cost(pts, np.append(labels, -1))
        worse.append(prior.cost(pts, exchanged) > true)
    assert np.mean(worse) > 0.8


def test_the_shape_cost_ignores_the_hand_size_and_unlabeled_points(user4_frames):
    prior = ShapePrior.of(default_markerset())
    frame, labels = user4_frames[0], np.arange(19)
    cost = prior.cost(frame, labels)
    assert 0.0 <= cost < Z2_CAP * len(prior.a)
    np.testing.assert_allclose(prior.cost(1.3 * frame, labels), cost)
    assert prior.cost(frame, np.full(19, -1)) == 0.0


def test_a_marker_set_without_the_pairs_has_no_shape_cost():
    other = MarkerSet("three", tuple(Marker(n, "wrist", "palm") for n in "ABC"),
                      ("A", "B", "C"), (30.0, 30.0, 30.0))
    prior = ShapePrior.of(other)
    assert len(prior.a) == 0 and prior.cost(np.eye(3), np.arange(3)) == 0.0
