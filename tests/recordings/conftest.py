"""Writers for recording fixtures (Motive CSV, C3D) and the small han2018 fixture (mm)."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
MOTIVE_SCALE = {"Millimeters": 1.0, "Centimeters": 0.1, "Meters": 0.001}


@pytest.fixture(scope="session")
def han_right() -> Path:
    """8 frames of han2018 User1 sequence 10, right hand (see tests/fixtures/README.md)."""
    return FIXTURES / "han2018_user1_seq10_right_8frames.trc"


def _cell(v: object) -> str:
    if isinstance(v, str):
        return v
    return "" if np.isnan(v) else f"{v:.10g}"


def write_motive_csv(
    path: Path,
    frames_mm: np.ndarray,
    names: list[str],
    *,
    unit: str = "Millimeters",
    rate: float = 120.0,
    asset: str = "Hand",
    numbered: bool = True,
    label_col: int = 1,
    parent_row: bool = False,
    extras: bool = True,
    timecode: bool = False,
) -> Path:
    """A Motive 1.23-style CSV export; NaN is written as an empty cell.

    extras: add rigid-body, rigid-body-marker and unlabeled-marker columns around the labeled
    Marker columns (the reader must skip them). timecode: a ``TimeCode`` column after the time,
    with empty header cells above it (as some Motive versions write).
    """
    n_frames = len(frames_mm)
    scale = MOTIVE_SCALE[unit]
    meta = [
        "Format Version", "1.23", "Take Name", "Take 2026-12-14 hand", "Take Notes", "",
        "Capture Frame Rate", f"{rate:.6f}", "Export Frame Rate", f"{rate:.6f}",
        "Capture Start Time", "2026-12-14 06.00.00.000 PM", "Capture Start Frame", "0",
        "Total Frames in Take", str(n_frames), "Total Exported Frames", str(n_frames),
        "Rotation Type", "Quaternion", "Length Units", unit, "Coordinate Space", "Global",
    ]  # fmt: skip
    # columns: (type, name, id, kind, axis, values (F,) in the file's unit)
    cols: list[tuple[str, str, str, str, str, np.ndarray]] = []
    rng = np.random.default_rng(0)
    if extras:
        for axis in "XYZW":
            cols.append(("Rigid Body", asset, "1", "Rotation", axis, rng.random(n_frames)))
        for axis in "XYZ":
            cols.append(("Rigid Body", asset, "1", "Position", axis, rng.random(n_frames)))
        cols.append(("Rigid Body", asset, "1", "Mean Marker Error", "", rng.random(n_frames)))
        for axis in "XYZ":
            cols.append(("Rigid Body Marker", f"{asset}:Marker1", "1", "Position", axis,
                         rng.random(n_frames)))  # fmt: skip
        cols.append(("Rigid Body Marker", f"{asset}:Marker1", "1", "Marker Quality", "",
                     rng.random(n_frames)))  # fmt: skip
    for m, name in enumerate(names):
        label = f"{asset}:{m:02d}_{name}" if numbered else f"{asset}:{name}"
        for a, axis in enumerate("XYZ"):
            cols.append(("Marker", label, f"{m + 100:X}", "Position", axis,
                         frames_mm[:, m, a] * scale))  # fmt: skip
    if extras:
        for a, axis in enumerate("XYZ"):
            cols.append(("Marker", "Unlabeled 1000", "1000", "Position", axis,
                         rng.random(n_frames) + a))  # fmt: skip
    if timecode:
        stamps = np.array([f"15:26:46:{f % 120:02d}.02" for f in range(n_frames)], dtype=object)
        cols.insert(0, ("", "", "", "", "TimeCode", stamps))
    label_cells = (lambda lab: [lab, ""]) if label_col == 0 else (lambda lab: ["", lab])
    rows = [meta, []]
    rows.append(label_cells("Type") + [c[0] for c in cols])
    rows.append(label_cells("Name") + [c[1] for c in cols])
    rows.append(label_cells("ID") + [c[2] for c in cols])
    if parent_row:
        rows.append(label_cells("Parent") + [c[1].split(":")[0] for c in cols])
    rows.append(["", ""] + [c[3] for c in cols])
    rows.append(["Frame", "Time (Seconds)"] + [c[4] for c in cols])
    for f in range(n_frames):
        rows.append([str(f), f"{f / rate:.6f}"] + [_cell(c[5][f]) for c in cols])
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    return path


def write_c3d(
    path: Path,
    frames_mm: np.ndarray,
    names: list[str],
    *,
    unit: str = "mm",
    rate: float = 120.0,
) -> Path:
    """A C3D file with POINT data; NaN markers get residual -1 (ezc3d's 'missing')."""
    import ezc3d

    scale = {"mm": 1.0, "cm": 0.1, "m": 0.001}[unit]
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c3d.add_parameter("POINT", "UNITS", [unit])
    n_frames, n_markers = frames_mm.shape[:2]
    points = np.ones((4, n_markers, n_frames))
    points[:3] = np.nan_to_num(frames_mm.transpose(2, 1, 0) * scale)
    c3d["data"]["points"] = points
    residuals = np.zeros((1, n_markers, n_frames))
    residuals[0][np.isnan(frames_mm).any(axis=2).T] = -1.0
    c3d["data"]["meta_points"]["residuals"] = residuals
    c3d.write(str(path))
    return path


@pytest.fixture(scope="session")
def motive_writer() -> Callable[..., Path]:
    return write_motive_csv


@pytest.fixture(scope="session")
def c3d_writer() -> Callable[..., Path]:
    return write_c3d
