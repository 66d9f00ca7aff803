"""Fixtures for the labeling tests: a few hundred frames of han2018 User 4 (shipped demo data)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.labeling.corruption import mirror_x
from bridge.markerset import default_markerset
from bridge.recordings import load_recording

DATA = Path(__file__).resolve().parents[2] / "bridge" / "data"
MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture(scope="session")
def markerset():
    return default_markerset()


@pytest.fixture(scope="session")
def user4_frames(markerset) -> np.ndarray:
    """(600, 19, 3) mm: the demo recordings of User 4, left hands mirrored into right hands."""
    out = []
    for side in ("left", "right"):
        rec = load_recording(DATA / f"demo_{side}.trc")
        x = rec.in_markerset(markerset)
        out.append(mirror_x(x) if rec.side == "left" else x)
    return np.concatenate(out)


@pytest.fixture(scope="session")
def labeler():
    from bridge.labeling import Labeler

    return Labeler.from_models(MODELS)
