"""Shared fixtures for the IK tests: the default model and a short synthetic sequence."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.ik import Calibration, HandModel
from bridge.ik.synthetic import Sequence, synthetic_hand


@pytest.fixture(scope="session")
def default_model() -> HandModel:
    return HandModel.build(Calibration.default(), side="right")


@pytest.fixture(scope="session")
def right_sequence() -> Sequence:
    """60 frames of the default hand, right side, 0.5 mm noise, no missing markers."""
    rng = np.random.default_rng(1)
    return synthetic_hand(Calibration.default(), rng, 60, scale_range=(1.0, 1.0),
                          side="right", max_missing=0)
