"""frame_cost: measures tracking frames and their IK part on the shipped recording."""

from __future__ import annotations

import pytest

from bridge.evaluation.frame_cost import measure
from bridge.labeling.model import DEFAULT_MODELS


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_tracking_frames_dominate_and_ik_is_part_of_the_time():
    r = measure(60, 2, bursts=False)
    assert len(r["total"]) == 60
    assert (~r["cnn"]).sum() >= 50  # the first frame relabels, then tracking carries
    assert (r["ik"] > 0).all() and (r["ik"] < r["total"]).all()
    assert r["correct"].mean() > 0.95  # scored like the bench: every marker of both hands


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_the_score_is_the_same_on_every_run():
    a, b = measure(40, 2, bursts=True), measure(40, 2, bursts=True)
    assert (a["correct"] == b["correct"]).all() and (a["cnn"] == b["cnn"]).all()
