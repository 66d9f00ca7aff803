"""Multi-n's vote fusion on hand-made views (no network)."""

import numpy as np

from bridge.labeling.fusion import View, vote

GATE = 30.0


def view(labels, cost, n_markers=3):
    """A view whose squared distances are 1 for its own labels and 400 elsewhere."""
    labels = np.asarray(labels)
    d2 = np.full((len(labels), n_markers), 400.0)
    d2[labels >= 0, labels[labels >= 0]] = 1.0
    return View(labels, cost, d2)


def test_the_labels_most_good_views_agree_on_win_over_the_cheapest_view():
    cheapest = view([1, 0, 2], 2.0)
    agreeing = [view([0, 1, 2], c) for c in (2.1, 2.2, 2.3, 2.4)]
    poor = [view([2, 1, 0], c) for c in (50.0, 60.0)]
    fused = vote([cheapest, *agreeing, *poor], GATE)
    np.testing.assert_array_equal(fused.labels, [0, 1, 2])


def test_views_far_costlier_than_the_best_hardly_count():
    good = view([0, 1, 2], 1.0)
    median = view([0, 1, 2], 5.0)
    bad = [view([2, 1, 0], 500.0) for _ in range(3)]
    np.testing.assert_array_equal(vote([good, median, *bad], GATE).labels, [0, 1, 2])


def test_the_fused_cost_is_that_of_the_fused_labels_in_their_best_view():
    a = view([0, 1, 2], 3.0)
    b = View(np.array([0, 1, 2]), 12.0, np.full((3, 3), 4.0))
    assert vote([a, b], GATE).cost_mm2 == 3.0
    # a point left without label costs gate^2, like an unmatched pair in matching.match
    c = view([0, -1, 2], 2.0 + GATE**2)
    assert vote([c, c], GATE).cost_mm2 == 2.0 + GATE**2


def test_ghosts_nobody_votes_for_stay_unlabeled_and_known_labels_are_kept():
    views = [view([0, 1, 2, -1], 1.0), view([0, 1, 2, -1], 2.0)]
    assert vote(views, GATE).labels[3] == -1
    known = np.array([-1, -1, -1, 2])
    fused = vote(views, GATE, known)
    assert fused.labels[3] == 2 and 2 not in fused.labels[:3]
