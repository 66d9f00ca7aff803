"""tracking_eval: the oracle labeler keeps known labels, and the demo recording tracks well."""

from __future__ import annotations

import numpy as np

from bridge.evaluation.tracking_eval import OracleLabeler, evaluate
from bridge.tracking.tracker import TrackerConfig
from tests.conftest import demo_path


def test_oracle_keeps_known_labels_and_leaves_taken_ones_free():
    oracle = OracleLabeler()
    oracle.truth = np.array([0, 1, 2, 3])
    res = oracle.label(np.zeros((4, 3)), method="palmp", side="right",
                       known=np.array([1, -1, -1, -1]))
    assert res.labels.tolist() == [1, -1, 2, 3] and oracle.calls == 1


def test_the_demo_hands_track_and_the_shape_terms_matter():
    paths = [demo_path("left"), demo_path("right")]
    full = evaluate(paths, TrackerConfig())
    plain = evaluate(paths, TrackerConfig(shape_weight_mm2=0.0, suspect_z2=0.0))
    assert full["frames"] == 600 and full["accuracy"] >= 0.99
    assert plain["accuracy"] < full["accuracy"]
