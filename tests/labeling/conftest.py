"""Fixtures for the labeling tests: User 4 frames (shipped demo data, never seen in training)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.labeling.corruption import mirror_x

MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="session")
def user4_frames(demo_frames) -> np.ndarray:
    """(600, 19, 3) mm: both demo hands of User 4, the left one mirrored into a right hand."""
    return np.concatenate([mirror_x(demo_frames["left"]), demo_frames["right"]])


@pytest.fixture(scope="session")
def labeler():
    from bridge.labeling import Labeler

    return Labeler.from_models(MODELS)
