"""Motive CSV exports: round trips to (F, M, 3) mm with NaN, names, units, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.errors import MissingMarkers, RecordingError
from bridge.markerset import default_markerset
from bridge.recordings import load_recording
from bridge.recordings.motive_csv import read_motive_csv


@pytest.fixture(scope="module")
def truth(han_right: Path) -> np.ndarray:
    """(8, 19, 3) mm with a few occlusions."""
    frames = load_recording(han_right).in_markerset(default_markerset()).copy()
    frames[2, 5] = np.nan
    frames[3:6, 18] = np.nan
    return frames


NAMES = list(default_markerset().names)


@pytest.mark.parametrize("unit", ["Millimeters", "Centimeters", "Meters"])
@pytest.mark.parametrize(
    "numbered,label_col,parent,timecode", [(True, 1, False, False), (False, 0, True, True)]
)
def test_round_trip(
    tmp_path: Path, motive_writer, truth: np.ndarray, unit: str, numbered: bool,
    label_col: int, parent: bool, timecode: bool,
) -> None:  # fmt: skip
    path = motive_writer(tmp_path / "take.csv", truth, NAMES, unit=unit, numbered=numbered,
                         label_col=label_col, parent_row=parent, timecode=timecode)  # fmt: skip
    rec = load_recording(path)
    assert rec.rate_hz == 120.0 and len(rec) == 8
    assert rec.labels == NAMES  # rigid bodies, their markers and unlabeled markers skipped
    got = rec.in_markerset(default_markerset())
    np.testing.assert_array_equal(np.isnan(got), np.isnan(truth))
    np.testing.assert_allclose(got, truth, rtol=1e-8, atol=1e-6)


def test_unknown_markers_are_reported_missing_ones_raise(
    tmp_path: Path, motive_writer, truth: np.ndarray
) -> None:
    names = NAMES[:-1] + ["Elbow"]
    rec = read_motive_csv(motive_writer(tmp_path / "t.csv", truth, names))
    assert rec.unknown_markers(default_markerset()) == ["Hand:18_Elbow"]
    with pytest.raises(MissingMarkers, match="BackHand3"):
        rec.in_markerset(default_markerset())


def test_side_from_the_file_name(tmp_path: Path, motive_writer, truth: np.ndarray) -> None:
    rec = read_motive_csv(motive_writer(tmp_path / "left_take.csv", truth, NAMES))
    assert rec.side == "left"


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


def test_truncated_file_names_the_line(tmp_path: Path, motive_writer, truth) -> None:
    path = motive_writer(tmp_path / "t.csv", truth, NAMES)
    text = path.read_text()
    path.write_text(text[: len(text) - len(_lines(path)[-1]) // 2])
    with pytest.raises(RecordingError, match=r"t\.csv:15: .* cells, expected at least"):
        read_motive_csv(path)


def test_malformed_number_names_the_line(tmp_path: Path, motive_writer, truth) -> None:
    path = motive_writer(tmp_path / "t.csv", truth, NAMES, extras=False)
    lines = _lines(path)
    cells = lines[9].split(",")
    cells[4] = "12.3.4"
    lines[9] = ",".join(cells)
    path.write_text("".join(lines))
    with pytest.raises(RecordingError, match=r"t\.csv:10: could not convert .*12\.3\.4"):
        read_motive_csv(path)


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda ls: ["Frame,Time\n"] + ls[1:], r":1: not a Motive CSV"),
        (lambda ls: [ls[0].replace("Millimeters", "Inches")] + ls[1:], "unknown length unit"),
        (lambda ls: [ls[0].replace("120.000000", "fast")] + ls[1:], "unreadable frame rate"),
        (lambda ls: [ls[0].replace("120.000000", "0")] + ls[1:], "must be positive"),
        (lambda ls: ls[:6], "no 'Frame,Time"),
        (lambda ls: ls[:7], "no frames"),
        (lambda ls: [ls[0], ls[1]] + ls[3:], "no 'Type' header row"),
    ],
)
def test_bad_headers(tmp_path: Path, motive_writer, truth, edit, match: str) -> None:
    path = motive_writer(tmp_path / "t.csv", truth, NAMES)
    path.write_text("".join(edit(_lines(path))))
    with pytest.raises(RecordingError, match=match):
        read_motive_csv(path)


def test_no_marker_columns(tmp_path: Path, motive_writer, truth) -> None:
    path = motive_writer(tmp_path / "t.csv", truth[:, :0], [])
    with pytest.raises(RecordingError, match="no labeled Marker position columns"):
        read_motive_csv(path)


def test_missing_file_and_binary_file(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="nope.csv"):
        read_motive_csv(tmp_path / "nope.csv")
    (tmp_path / "b.csv").write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(RecordingError, match="b.csv"):
        read_motive_csv(tmp_path / "b.csv")


def test_unlabeled_markers_are_kept_when_asked(tmp_path: Path, motive_writer, truth) -> None:
    path = motive_writer(tmp_path / "take.csv", truth, NAMES)
    rec = load_recording(path, unlabeled=True)  # a capture to label: every marker
    assert rec.labels == NAMES + ["Unlabeled 1000"]  # rigid-body markers still left out
    np.testing.assert_allclose(rec.in_markerset(default_markerset()), truth, atol=1e-6)
    only = motive_writer(tmp_path / "t.csv", truth[:, :0], [])
    assert read_motive_csv(only, unlabeled=True).labels == ["Unlabeled 1000"]
